# A forward sensor tilted 15 degrees up (in FRD a positive pitch looks up), e.g. to see more
# of a steep face above the vehicle while it climbs along it.
frame: FRD
position_m: [0.12, 0.0, -0.05]
rpy_deg: [0.0, 15.0, 0.0]
