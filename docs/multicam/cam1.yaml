# Camera cam1 of the two-camera example (behind the person's right shoulder, looking past them at the hand-over point: the body hides the resting hand from it).
# Run: handtrack serve --config docs/multicam/cam1.yaml
camera: {name: cam1, frame_id: cam1_rgb_optical_frame}
source:
  kind: synthetic
  scenario: arm_handover   # the robot's arm reaches the hand-over point
  shared_world: true       # every camera renders the same world at the same wall-clock moment
  seed: 0
robot:
  position_frame: base              # one hand-over point for every camera, in the base frame
  position_m: [0.5, 0.303, 1.14]
  base_frame_id: base_link
  base_from_camera: {translation_m: [-1.6, 1.9, 1.6], rotation_xyzw: [-0.414148, 0.670106, -0.523989, 0.323843]}
output: {frame: base}      # positions in base_link: what the fusion (and a controller) wants
zenoh:
  enabled: true
  connect: ["tcp/127.0.0.1:7447"]   # the fusion service listens here
server: {port: 8002}
