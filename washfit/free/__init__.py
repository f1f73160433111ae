"""Free-plow scenes: the bed's growth per lap (sigma), emerging wavelength, a ladder's v_c."""
