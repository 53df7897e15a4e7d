# A simulated station: the simulated rig is the device. `stria record --rig config/station.sim.yaml --out S` runs
# the real recording path (V4L2 camera code on a fake device, software sync, crash-safe session writing) on a
# virtual clock, and the session carries ground truth, so `stria reconstruct S --out S/reconstruction` is measured.
camera:
  kind: sim
  device: /dev/video0        # the fake device's node name (used in messages)
  exposure_us: 10000
projector:
  kind: sim
sync:
  policy: software
  latency_ms: 70             # the simulated projector lags 60 ms (sim.latency_ms); `stria devices --measure-latency` finds it
sim:
  scene: plane               # plane, sphere, box, step, vgroove, bunny
  distance_mm: 500
  scale: 0.25                # of the default rig: camera 320x256, projector 256x192
  noise: 0.01
  latency_ms: 60             # the truth the sync policy does not know
  fps: 30
  timestamp_soe: true        # false: end-of-frame timestamps, as vivid gives
  camera_gamma: 1.0          # the simulated camera's gamma; stria calibrate --measure-response finds it
  turntable: false           # true: the scene (sphere, box, bunny; or the board) on a turntable that turns itself to
                             # each view's angle (stria record --views 12); the object's axis is written to the session
  turntable_axis: [0, -1, 0] # camera frame, through (0, 0, distance_mm); up in the image
  # faults: [{kind: enodev, sequence: 60}]   # unplug the camera at frame 60 (also eintr, eagain, error, eio, drop)
  # replug_after_ms: 1500      # after an unplug the camera comes back this long after it was closed (-1 = never)
