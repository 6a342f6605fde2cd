# A push asked for in the report's action space, for action_sampler to ground on the object's
# contour into a PushCommand (or refuse, with the reason, on /push/result).
std_msgs/Header header            # frame_id: world
uint64 push_id                    # chosen by the sender, echoed in the PushCommand and PushResult
string source                     # "mppi", "rclpy", ...
PushAction action                 # the (phi, theta, l) to push with
geometry_msgs/Pose2D object_pose  # object state x_t the push was planned from (world frame)
uint64 trajectory_id              # the sender's trajectory or episode; 0 if none
