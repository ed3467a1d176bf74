# handtrack configuration. Every key is optional: a missing key takes the default shown here.
# The same model validates PATCH /api/config at run time; unknown keys are rejected.
# Units are in the names: _m metres, _s seconds. Positions are in the camera optical frame
# (x right, y down, z forward).

camera:
  frame_id: camera          # frame_id of every published message

source:
  kind: synthetic           # synthetic | replay
  scenario: handover        # synthetic scene (a person reaching towards the robot and back)
  resolution: vga           # vga (640x480) | qvga (320x240), synthetic only
  fps: 30                   # synthetic frame rate, Hz
  seed: 0                   # synthetic scene seed: person, skin tone, clothes, distance
  path: null                # replay: the .npz recording
  loop: true                # replay: start again at the end (false: stop, state waiting)
  realtime: true            # replay: at the recorded rate (false: as fast as possible)

robot:
  # The hand-over point of the robot, beside the camera: 0.5 m right, 0.6 m below and 0.3 m
  # ahead of it in the room, expressed in the camera frame (which looks down by 20 degrees).
  position_m: [0.5, 0.46, 0.49]

skin:
  color_space: ycbcr        # ycbcr | hsv | normrg
  stride: 2                 # sample every n-th pixel in each direction (1 = all pixels)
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
  cluster:                  # Euclidean clustering (kd-tree on a voxel-downsampled cloud)
    voxel_m: 0.01
    tolerance_m: 0.03
    min_points: 30          # cluster sizes count sampled points (see stride)
    max_points: 50000
  palm_offset_m: 0.025      # palm centre lies this far behind the visible skin, along the ray

face:
  remove_near_head: true    # drop skin points within radius_m of the /head joint
  radius_m: 0.16
  head_max_age_s: 1.0       # the last /head seen is used this long after the skeleton is lost

skeleton:
  hand: nearest             # nearest (to the robot) | left | right; body trackers mirror sides

selector:
  mode: prox                # prox: skin if farther than switch_distance_m from the skeleton hand
  switch_distance_m: 0.10
  skeleton_max_age_s: 0.2   # an older skeleton counts as absent

health:
  wait_timeout_s: 0.5       # no skin hand for this long: state waiting, no position published

server:
  host: 127.0.0.1           # bind address; --host overrides
  port: 8000                # --port overrides
  client_queue: 8           # messages queued per WebSocket client before the oldest is dropped
