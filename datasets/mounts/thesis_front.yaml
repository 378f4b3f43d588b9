# The thesis's front mount: the TeraRanger (or a RealSense) on the front of the Intel Aero
# frame, looking straight ahead, level with the arms. The thesis gives no measured offsets:
# these are the Aero's front edge (about 17 cm ahead of the centre, 3 cm above it). Measure
# your own aircraft and give the numbers in PX4's body axes (FRD: forward, right, down).
frame: FRD
position_m: [0.17, 0.0, -0.03]
rpy_deg: [0.0, 0.0, 0.0]
