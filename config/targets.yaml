# Lab colour profiles of the targets (OpenCV 8-bit Lab: L 0..255 for 0..100, a and b offset by
# 128), for the Kinect and stereo trackers. open_px / close_px: morphology kernel sizes (px);
# min_area_px: the smallest blob kept. Tuned on the simulator's rendering (see tests).
profiles:
  ball:     {lab_min: [20, 160, 135], lab_max: [200, 255, 255], open_px: 3, close_px: 5, min_area_px: 15, doc: red ball}
  bullseye: {lab_min: [20, 160, 135], lab_max: [200, 255, 255], open_px: 3, close_px: 9, min_area_px: 15, doc: red rings of the bulls-eye}
  mouth:    {lab_min: [10, 150, 120], lab_max: [120, 220, 175], open_px: 1, close_px: 3, min_area_px: 8, doc: the smiley's dark red mouth}
  glove:    {lab_min: [120, 150, 100], lab_max: [255, 210, 140], open_px: 3, close_px: 5, min_area_px: 20, doc: pink glove}
  palm:     {lab_min: [20, 120, 20], lab_max: [200, 170, 100], open_px: 3, close_px: 5, min_area_px: 10, doc: blue palm circle}
  cube:     {lab_min: [60, 20, 130], lab_max: [240, 110, 220], open_px: 3, close_px: 5, min_area_px: 10, doc: green cube}
  marker:   {lab_min: [120, 140, 170], lab_max: [255, 200, 230], open_px: 3, close_px: 5, min_area_px: 15, doc: orange calibration sphere}
