# A push action in the report's parameterisation (Sec. III): the contour point is the one whose
# direction from the centre of mass best matches phi, the push leaves it at angle theta to the
# inward normal, and the length is a fraction of max_push_length_m.
float64 phi              # rad, in [-pi, pi]
float64 theta            # rad, in [-pi/2, pi/2]
float64 length_fraction  # l in [0, 1]
