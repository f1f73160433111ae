"""Free-plow scenes: growth of the bed per lap (sigma), emerging wavelength, the velocity ladder's measured v_c."""
