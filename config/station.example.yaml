# A Stria station: one V4L2 camera, one projector, how they are synchronised, what is projected.
# Used by `stria record --rig station.yaml --out SESSION` and `stria devices --measure-latency --rig station.yaml`.
# Every key is optional except camera.device (and the projector's geometry for kind: display); the values below
# are the defaults unless marked "example". docs/devices.md explains the choices.

camera:
  kind: v4l2                 # v4l2 (a real camera) or sim (the simulated rig, see config/station.sim.yaml)
  # The stable name udev makes for the camera (`stria devices` lists it); /dev/videoN can change between boots.
  device: /dev/v4l/by-id/usb-046d_HD_Pro_Webcam_C920_12345678-video-index0   # example
  width: 1280                # pixels requested; the driver's nearest size is used (the log says when it differs)
  height: 720
  # Pixel formats in order of preference; the first the camera offers is used. GREY/Y16/YUYV are lossless;
  # MJPG is lossy (block artefacts hurt decoding): keep it last.
  pixel_formats: [GREY, Y16, Y12, Y10, YUYV, RGGB, BA81, GRBG, GBRG, MJPG]
  fps: 30                    # requested; the driver's choice is used
  buffers: 4                 # mmap buffers, 2-8; 3-4 keep few stale frames queued
  # Manual controls (structured light needs every automatic mode off). Auto modes are switched off first, then
  # the value is written and read back; a control the camera lacks is reported and skipped. -1 = leave as is.
  exposure_us: 33333         # example: 2 frame periods of a 60 Hz projector (avoids DLP banding); V4L2 unit 100 us
  gain: 0                    # example; device units
  white_balance_k: 4600      # example; kelvin
  focus: 0                   # example; device units (0 = infinity on most UVC cameras)
  backlight_compensation_off: true
  power_line_frequency: 1    # example; 0 off, 1 = 50 Hz, 2 = 60 Hz
  frame_timeout_ms: 2000     # longest wait for one frame
  max_stream_restarts: 3     # EIO recoveries before the scan stops
  settle_frames: 2           # frames discarded after the controls are set

projector:
  kind: display              # display (an X output, window placed pixel for pixel), lightcrafter (DLPC350 over USB),
                             # v4l2_output (a V4L2 output node; vivid's loop in CI), sim
  # display: the XRandR output and its geometry in the X screen, as `stria devices` prints them. The output must
  # exist with exactly this geometry, or the scan does not start.
  output: HDMI-1             # example
  output_x: 1920             # example
  output_y: 0
  output_width: 1024         # example
  output_height: 768         # example
  # region_x/region_y/region_width/region_height: a window inside the output (0 = the whole output)
  # lightcrafter: exposure_us / period_us per pattern (exposure = period or <= period - 230 us) and LED currents
  # exposure_us: 16667
  # period_us: 16667
  # led_red: 100
  # led_green: 100
  # led_blue: 100
  # v4l2_output: the output node, the size asked for (the driver's is used), formats, mmap buffers (queue depth
  # adds latency: keep 2-3), and the longest wait for the output to take a pattern
  # device: /dev/video1
  # width: 640
  # height: 480
  # pixel_formats: [GREY, YUYV]
  # buffers: 3
  # show_timeout_ms: 2000

sync:
  policy: software           # software (latency-gated) or hardware (LightCrafter TRIG_OUT to the camera trigger)
  # From Show() returning to the pattern being fully on the output, as the camera sees it. Measure it at the
  # station with `stria devices --measure-latency --rig station.yaml` and put its recommendation here.
  latency_ms: 120            # example
  max_frames: 12             # software: frames examined per show before showing the pattern again
  max_retries: 2             # re-shows (software) or sequence restarts (hardware) before the scan stops
  frame_shift: 0             # hardware: frames between the sequence start and pattern 0

patterns:
  family: gray               # the projector's size is filled in; params override GrayCodeOptions keys
  # family: colour-stripes   # one colour frame (docs/colour-stripes.md): needs a colour camera format (YUYV,
  #                          # Bayer, MJPG) and a display projector; params: stripe_width_px, spacing_px, k, n
  # params: {columns: "true", rows: "true", inverses: "true"}

# calibration: station-calibration.yaml   # recorded with every scan (copied into the session)
