"""The paper's model: lift-force model functions and the linear stability (sigma, v_c, k*)."""
