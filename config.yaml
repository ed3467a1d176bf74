# handtrack configuration. Every key is optional: a missing key takes the default shown here.
# The same model validates PATCH /api/config at run time; unknown keys are rejected.
# Units are in the names: _m metres, _s seconds. Positions are in the camera optical frame
# (x right, y down, z forward). Ranges are [low, high].

camera:
  frame_id: camera          # frame_id of every published message
  name: cam0                # this camera's name in Zenoh keys: handtrack/<name>/...

source:
  kind: synthetic           # synthetic | replay | rosbag | camera
  scenario: handover        # synthetic scene: handover, under_car, arm_swap, elbow_as_hand, frozen_joint,
                            # hand_near_face, skin_distractor, lighting_drift, fast_motion, hand_leaves, two_people;
                            # several cameras (shared_world): arm_handover
  resolution: vga           # vga (640x480) | qvga (320x240), synthetic only
  fps: 30                   # synthetic frame rate, Hz
  seed: 0                   # synthetic scene seed: person, skin tone, clothes, distance, speed
  shared_world: false       # synthetic: one world for several servers (camera at robot.base_from_camera,
                            # world = base frame, scene time = wall clock): see docs/multicam/
  path: null                # replay: the .npz recording; rosbag: the bag (file, or ROS 2 directory)
  loop: true                # replay/rosbag: start again at the end (false: stop, state waiting)
  realtime: true            # replay/rosbag: at the recorded rate (false: as fast as possible)
  speed: 1.0                # replay/rosbag: N x the recorded rate
  device: openni2           # camera: openni2 (OpenCV's OpenNI2 backend) | realsense
  topics:                   # rosbag topics (Kinect driver defaults)
    color: /camera/rgb/image_color              # sensor_msgs/Image rgb8 | bgr8
    depth: /camera/depth_registered/image_raw   # sensor_msgs/Image 16UC1 mm | 32FC1 m, registered
    camera_info: /camera/rgb/camera_info        # sensor_msgs/CameraInfo
    points: /camera/depth_registered/points     # organised XYZRGB PointCloud2 (when no images)
    tf: /tf                                     # the body tracker's frames
    tf_static: /tf_static
  frames:
    camera: camera_rgb_optical_frame            # tf frame of the colour camera (optical)
    joint: "{joint}_{user}"                     # openni_tracker: head_1, left_hand_1, ...

robot:
  # The hand-over point of the robot, beside the camera: 0.5 m right, 0.6 m below and 0.3 m
  # ahead of it in the room, expressed in the camera frame (which looks down by 20 degrees).
  position_m: [0.5, 0.46, 0.49]
  position_frame: camera    # camera | base: the frame position_m is given in
  base_frame_id: base_link  # the robot's base frame (Foxglove /tf: base -> camera)
  base_from_camera:         # the camera's pose in the base frame
    translation_m: [0.0, 0.0, 0.0]
    rotation_xyzw: [0.0, 0.0, 0.0, 1.0]

skin:
  color_space: ycbcr        # ycbcr | hsv | normrg | combined (all of `combined` agree) | model | kovac
  combined: [ycbcr, hsv, normrg]
  white_balance: none       # none | grey_world: take the light's colour cast off before the colour test
  cast_fallback: true       # no skin at all in a whole frame (not even a face): test it again with the cast taken off
  depth_first: true         # depth segmentation before colour (false: colour every pixel first, slow)
  stride: 2                 # sample every n-th pixel (at 640 px width; scaled with the width)
  depth:                    # depth segmentation, done first: only this band is colour-tested
    near_m: 0.5
    far_m: 3.5
  ycbcr:                    # OpenCV YCrCb, 0-255 each
    y: [30, 255]
    cr: [135, 180]
    cb: [80, 135]
  hsv:                      # OpenCV HSV: hue 0-180, saturation and value 0-255
    h: [0, 25]
    s: [40, 180]
    v: [50, 255]
  normrg:                   # r = R/(R+G+B), g = G/(R+G+B)
    r: [0.36, 0.60]
    g: [0.24, 0.37]
  model:                    # color_space: model, the trained likelihood table (scripts/train_skin_model.py)
    threshold: 0.0          # skin above this log-likelihood ratio (nats; 0: as likely skin as not)
  calibration:              # per-person skin colour (status page: "calibrate now")
    mode: "off"             # off | auto (learn from a vouched-for face, then the hand) | fixed (the values below)
    crcb_mean: null         # fixed: the person's mean chroma (Cr, Cb), 0-255
    crcb_cov: null          # fixed: its covariance (c_rr, c_rb, c_bb)
    max_distance: 3.0       # skin within this Mahalanobis distance of the person's colour ...
    min_llr: -3.0           # ... and not ruled out by the trained model
  adaptive:                 # automatic threshold tuning from inside the followed hand (and a vouched-for face at start)
    enabled: true
    rate: 0.25              # how fast the tuned ranges follow, per frame
    gate: 0.1               # learn from pixels this far outside the current range (fraction of scale)
    min_width: 0.08         # narrowest tuned range (fraction of scale)
    limits:                 # hard limits: tuned ranges never leave these
      ycbcr:
        y: [20, 255]
        cr: [120, 200]
        cb: [60, 150]
      hsv:
        h: [0, 35]
        s: [15, 230]
        v: [20, 255]
      normrg:
        r: [0.30, 0.75]
        g: [0.18, 0.40]
  cluster:                  # Euclidean clustering (kd-tree on a voxel-downsampled cloud)
    voxel_m: 0.015
    tolerance_m: 0.03
    min_points: 30          # cluster sizes count sampled points (see stride)
    min_points_depth_m: 0.0 # > 0: farther, as much surface as min_points samples at this depth also counts
    max_points: 50000       # a region is not yet a hand: see hand: below
  palm_offset_m: 0.025      # palm centre lies this far behind the visible skin, along the ray
  depth_noise: auto         # the depth noise against the Kinect-class model (1: as it, 0: none); auto: measured

face:
  remove_near_head: true    # drop skin points within radius_m of the /head joint (or the last face seen)
  radius_m: 0.16
  head_max_age_s: 1.0       # the last /head or face seen is used this long after losing it
  drop_behind: true         # drop skin on the far side of the person from the robot (by depth): beyond the face + behind_margin_m or the skeleton down to the hips + 10 cm
  behind_margin_m: 0.3
  detector:                 # OpenCV Haar frontal-face cascade, in its own node, at its own rate
    enabled: false
    every_n_frames: 6       # 30 Hz / 6 = 5 Hz
    scale_factor: 1.1
    min_neighbors: 4
    min_face_m: 0.12        # smallest face searched, metres at the head's distance
    max_age_s: 1.0          # oldest detection still used
    overlap: 0.3            # a skin cluster this much inside a face box is removed
  head:                     # heads from depth and shape: faces removed with no /head and no detector
    enabled: true
    min_width_m: 0.115      # a face's silhouette width at its centre, narrowest ...
    max_width_m: 0.28       # ... and widest
    shoulders_ratio: 1.6    # the silhouette a head's height below is this much wider (the shoulders)
    layer_m: 0.15           # depth of the silhouette layer around the blob

hand:                       # what a hand candidate must look like, and how the followed hand keeps its identity
  min_size_m: 0.04          # shorter candidates are noise
  max_size_m: 0.20          # longer skin regions (bare forearm, skin-coloured sleeve or shirt) are split at their tips
  min_width_m: 0.03         # narrower: a sliver (a box's top seen edge-on), not a hand
  max_width_m: 0.17         # wider: a face, a box face, a torso
  length_m: 0.16            # how much of an extremity, from its tip, is the hand
  limb_width_m: 0.15        # behind a hand there is a limb narrower than this, not a wider surface
  flat_ratio: 0.18          # thickness (noise removed) below this share of the width: flat (box face, sheet, wall)
  arm_gate_m: 0.18          # with a healthy skeleton: farther than this from both hand joints is not a hand
  acquire_frames: 2         # no followed hand: a candidate seen this many frames in a row (at once if the skeleton agrees)
  confirm_frames: 3         # a candidate away from the followed hand must be seen this many times to take over
  gate_m: 0.10              # a candidate this near the prediction (plus 3 sigma) is the followed hand
  switch_margin_m: 0.03     # a confirmed hand nearer the robot by more than this takes over
  border_px: 2              # touching the image border: cut, its size is a lower bound
  attached: true            # with no healthy skeleton a candidate must lie on a surface as wide as a body (floor off) to start a track

track:                      # Kalman filter on the skin hand and the search region it predicts
  kalman: true
  roi: true
  accel_noise: 8.0          # m/s^2
  measurement_noise_m: 0.01 # at 1.5 m; grows with the square of distance
  roi_margin_m: 0.15        # region half-size around the predicted hand...
  roi_sigmas: 3.0           # ...plus this many predicted standard deviations
  full_frame_every: 10      # search the whole frame every n frames (a nearer hand may appear)
  lost_after_s: 0.5         # forget the track after this long without a hand

skeleton:
  hand: nearest             # nearest (to the robot) | left | right; body trackers mirror sides
  source: frame             # frame (synthetic, recording, bag) | rosbridge (a body tracker elsewhere)
  rosbridge_url: ws://127.0.0.1:9090   # rosbridge: the tracker's rosbridge server
  tf_topic: /tf             # rosbridge: its tf2_msgs/TFMessage topic

selector:
  mode: prox                # prox | fusion
  switch_distance_m: 0.10   # prox: skin when farther than this from the skeleton hand
  skeleton_max_age_s: 0.2   # an older skeleton counts as absent
  frozen_frames: 3          # a skeleton hand repeated exactly this many frames is frozen (0: off)
  skeleton_jitter_m: 0.015  # a skeleton hand jittering more than this (measured over the last 15 frames, from the 5th on) does not replace the skin hand (0: off)
  fusion:
    window: 6               # last n estimates of both branches
    outlier_m: 0.08         # dropped when this far from the window's median

health:
  wait_timeout_s: 0.5       # no skin hand for this long: state waiting, no position published

predict:                    # /ws/hand?rate=HZ: constant-velocity prediction between frames
  max_horizon_s: 0.1        # never further than this after the last real estimate
  max_rate_hz: 1000         # highest rate a client may ask for

output:
  frame: camera             # camera | base: positions in the camera optical frame or the robot's base

rosbridge:                  # /rosbridge: the rosbridge v2 protocol for ROS tooling
  ros_version: 1            # 1: stamp {secs, nsecs} and header.seq; 2: stamp {sec, nanosec}
  max_queue: 100            # largest queue_length a subscriber may ask for

foxglove:                   # Foxglove: image, cloud, skeleton, candidates, hands (pip install 'handtrack-rgbd[foxglove]')
  enabled: false            # a live Foxglove WebSocket server
  host: 127.0.0.1
  port: 8765                # 0: any free port
  cloud_stride: 4           # every n-th depth-band pixel each way in /cloud
  image_width: 640          # /camera/image at most this wide (JPEG)
  jpeg_quality: 80

zenoh:                      # every topic on Zenoh (handtrack/<camera.name>/...), the WebSocket JSON
  enabled: false
  mode: peer                # peer | client
  connect: []               # e.g. [tcp/127.0.0.1:7447]
  listen: []                # e.g. [tcp/0.0.0.0:7447]
  multicast_scouting: false # find peers by UDP multicast
  health_period_s: 1.0

fuse:                       # handtrack fuse only: several cameras' outputs -> handtrack/<name>/hand_followed
  cameras: []               # camera names, or {name, base_from_camera} for a camera in its own frame
  name: fused
  max_age_s: 0.2            # a report older than this (stamp, against the newest) no longer counts: stale
  dead_s: 2.0               # no report for this long: dead (rejoins by itself)
  gate_m: 0.12              # farther than this from the fused track (or the others): an outlier, counted
  track_timeout_s: 0.5      # the fused track is forgotten after this long without a position
  sigma_m: 0.03             # standard deviation assumed for a report without covariance
  motion_sigma_m_s: 0.5     # growth of an older report's uncertainty while predicted to the fusion time

server:
  host: 127.0.0.1           # bind address; --host overrides
  port: 8000                # --port overrides
  client_queue: 8           # messages queued per WebSocket client before the oldest is dropped
  client_timeout_s: 5.0     # a client that stops reading is disconnected after about this long
  token: null               # set (8+ characters) to require "Authorization: Bearer TOKEN" for config changes
  protect_reads: false      # with a token: reads need it too (WebSockets: ?token=TOKEN)
  allowed_origins: []       # browser origins allowed on WebSockets besides the page's own
  max_body_bytes: 65536     # largest request body accepted
