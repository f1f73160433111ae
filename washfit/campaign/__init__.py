"""Campaign analysis (``washfit analyze``): a raw runs folder in; runs.csv, constants, report out.

Python use::

    from washfit.campaign import analyze_campaign
    result = analyze_campaign("synthetic_data/example_campaign", "out/example", tier="fast",
                              executor="processes", workers=2)
    result.summary.counts        # {"ok": ..., "warn": ..., "failed": ...}

Running a campaign on several machines
--------------------------------------
The ``dask`` executor sends one task per run to a dask.distributed cluster; the main process only
hashes the inputs, keeps the cache and writes the outputs, so only the workers need CPU. Every
worker must see the campaign folder under the same absolute path as the machine running
``washfit analyze`` (a shared filesystem: NFS, SMB, a cluster's scratch), and must have the same
washfit installed (``pip install 'washfit[dask]'``). The output folder is written by the main
process only.

1. By hand, on a few lab machines::

       machine-a$ dask scheduler                      # prints tcp://machine-a:8786
       machine-b$ dask worker tcp://machine-a:8786 --nthreads 1 --nworkers 4
       machine-c$ dask worker tcp://machine-a:8786 --nthreads 1 --nworkers 4
       machine-a$ washfit analyze /shared/campaign --out /shared/out/campaign \\
                      --executor dask --scheduler tcp://machine-a:8786

   (``--nthreads 1``: one run at a time per worker process, which bounds memory; use as many
   worker processes as cores.) ``dask ssh machine-a machine-b machine-c`` starts the same over SSH
   from one machine (the first host runs the scheduler; needs ``pip install asyncssh``).
2. On a batch system (SLURM, PBS, SGE, LSF), dask-jobqueue (``pip install dask-jobqueue``) starts
   the workers as batch jobs; the cluster lives as long as the Python process that made it, so run
   the campaign from the same script, on the login node or in a small job of its own::

       from dask_jobqueue import SLURMCluster
       from washfit.campaign import analyze_campaign

       with SLURMCluster(cores=8, processes=8, memory="16GB", walltime="02:00:00") as cluster:
           cluster.scale(jobs=4)                  # 4 jobs x 8 worker processes
           result = analyze_campaign("/shared/campaign", "/shared/out/campaign",
                                     executor="dask", scheduler=cluster.scheduler_address)
       print(result.summary.counts)

Tasks have explicit keys derived from the run's sha256 and the settings. A task catches the errors
of its run (reported as a failed run); dask retries a task only when its worker dies, and a run
whose worker keeps dying is reported as failed while the others carry on.
"""

__all__ = [
    "CampaignError",
    "CampaignResult",
    "analyze_campaign",
    "analyze_one",
    "default_campaign_dir",
    "exit_status",
]

# The runner (numpy, pandas, xarray, lmfit) is imported on first use of one of its names, so
# that ``washfit analyze --help`` can read the option values in washfit.campaign.choices without it.
_RUNNER_NAMES = tuple(__all__)


def __getattr__(name):
    if name in _RUNNER_NAMES:
        from washfit.campaign import runner

        return getattr(runner, name)
    raise AttributeError(f"module 'washfit.campaign' has no attribute {name!r}")
