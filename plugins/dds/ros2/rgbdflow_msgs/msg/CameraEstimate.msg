# One camera's filtered track (camera frame) as rgbdflow's dds.publish_estimates publishes it on
# rt/<prefix>/<camera_id>/estimate. Field for field the same as
# plugins/dds/idl/rgbdflow_msgs/msg/CameraEstimate.idl (DDS type rgbdflow_msgs::msg::dds_::CameraEstimate_).

# stamp: the capture's time (never the time of sending); frame_id: the camera id (its frame).
std_msgs/Header header
# The capture's tick (dense frame-set number from 0).
uint64 tick
# The rig's camera id, e.g. "k0", and its index in the publisher's rig.
string camera_id
int32 camera_index
# An estimate exists (filter initialised and healthy).
bool valid
# A measurement was used this tick (else prediction only).
bool measured
# State [x y z vx vy vz], camera frame, m and m/s.
float64[6] x
# P, row-major 6x6 over x.
float64[36] covariance
# The raw measured position when measured, m.
float64[3] measurement
# Last measured orientation, row-major 3x3 (columns: heading, left, up).
float64[9] rotation
# Z_n: distance from the camera, m.
float64 distance
# K_n: the camera's residual covariance, row-major 3x3, m^2.
float64[9] k
# The share of the position covariance that comes from the measurement noise, 0..1 (the
# camera's own error; the rest comes from the motion model, which every camera shares).
float64 measurement_share
# The truth_* fields hold the capture's ground truth (world frame).
bool has_truth
# Marker triangle centre (m), velocity (m/s), orientation robot body -> world, yaw (rad).
geometry_msgs/Point truth_position
geometry_msgs/Vector3 truth_velocity
geometry_msgs/Quaternion truth_orientation
float64 truth_yaw
# Bit c: camera c of the rig sees all three markers.
uint64 truth_visible_mask
