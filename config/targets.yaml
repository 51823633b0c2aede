# Lab colour profiles of the targets (OpenCV 8-bit Lab: L 0..255 for 0..100, a and b offset by
# 128), for the Kinect and stereo trackers. open_px / close_px: morphology kernel sizes (px);
# min_area_px: the smallest blob kept. Tuned on the simulator's rendering (TinyRenderer's default
# light, the cameras' colour noise; see tests/unit/test_segmentation.py): every profile keeps all
# of its target's pixels with a margin of >= 4 levels, and none of the skin, shirt, trousers,
# table, robot, cardboard box or smiley face. Shared colours: ball and bullseye are the same red;
# the mouth profile overlaps the ball's darkest pixels and the ball profile the mouth's brightest
# (b ~158..162); these targets never appear in the same scenario.
profiles:
  ball:     {lab_min: [25, 170, 158], lab_max: [125, 255, 255], open_px: 3, close_px: 5, min_area_px: 15, doc: red ball}
  bullseye: {lab_min: [25, 170, 158], lab_max: [125, 255, 255], open_px: 3, close_px: 9, min_area_px: 15, doc: red rings of the bulls-eye}
  mouth:    {lab_min: [10, 150, 136], lab_max: [100, 200, 162], open_px: 1, close_px: 3, min_area_px: 8, doc: the smiley's dark red mouth}
  glove:    {lab_min: [70, 150, 100], lab_max: [215, 200, 135], open_px: 3, close_px: 5, min_area_px: 20, doc: pink glove}
  palm:     {lab_min: [20, 150, 20], lab_max: [130, 195, 82], open_px: 3, close_px: 5, min_area_px: 10, doc: blue palm circle}
  cube:     {lab_min: [50, 30, 145], lab_max: [230, 105, 215], open_px: 3, close_px: 5, min_area_px: 10, doc: green cube}
  marker:   {lab_min: [85, 148, 160], lab_max: [235, 180, 215], open_px: 3, close_px: 5, min_area_px: 15, doc: orange calibration sphere}
# Tracker parameters, one entry per profile (hybrid_vs.perception.trackers.TrackerParams):
#   min_points       fewest 3D points averaged (after outlier rejection)
#   robust           true: average only the points in the densest depth window; false: the
#                    paper's plain centre of mass of all the blob's points
#   depth_window_m   width of that window (m): the target's depth extent, with some margin
#   center_offset_m  visible-surface centroid -> target centre along the viewing ray (m):
#                    2r/3 for a sphere of radius r, 0 for flat targets
#   min_depth_fraction  fewest of the blob's pixels with a valid depth, as a fraction (0: any)
#   kinect: / stereo: overrides for that sensor kind
# How each centre offset was obtained (no value comes from the simulator's truth):
#   ball, Kinect: physics, 2r/3 (r 0.04 m): the centroid of a sphere's visible cap lies 2r/3 in
#     front of its centre.
#   ball, stereo: 0 here, the sphere model's centre being the sphere's (physics); calibration
#     measures the stereo's own offset on the glossy ball (the ball on the marker's stand, seen
#     from the hand-eye poses: scripts/calibrate), which takes out its depth bias on the glossy
#     surface, and config/calibration.yaml's center_offsets_m replaces this value.
#   marker (matte, r 0.05): physics, 2r/3.
#   cube (0.04 m): geometry, s / (2 sqrt 3) for a cube seen along its diagonal (the Kinects'
#     corners) and s/2 face-on (the wrist).
#   bulls-eye: its drawing: four rings 2 mm thick stacked, the red centre in front; the outer red
#     ring, whose contour the circle model fits, lies two rings (4 mm) behind the front face that
#     the pointer touches: -0.004 along the plane's normal.
#   mouth, glove, palm: flat or thin, 0.
#   surface             geometry (hybrid_vs.perception.surface): circle for the bulls-eye, flat and
#     round (its outer contour cast onto the plane of its points, and the circle through it, which
#     holds where the pointer hides part of the ring); sphere for the wrist stereo's ball (below);
#     points, the centre of mass, for the rest.
#   self_filter         the wrist stereo leaves the tool's pixels out of the target (the mouth only):
#     the tool's shape (workcell.yaml tools), the hand-eye calibration and half the block matcher's
#     window (workcell.yaml stereo.correlation_window_px, stereo_image_proc's default); no number
#     tuned. Chosen on dev builds 3 and 5: the straw's spread disparity had put the mouth 1-3 mm in front.
#   surface sphere      the wrist stereo's ball (hybrid_vs.perception.surface.sphere_centre): the
#     direction from the cone of the blob's outer contour, the distance from its points on a
#     sphere of radius_m (the ball's 0.04 m, as replanner.yaml's goal has it; a test checks they
#     agree); no number tuned. Chosen on dev build 3's follow circle: the touch tool in front of
#     the ball hid up to a quarter of its disk, and the highlight and the dark limb left a fifth
#     of it out of the colour profile, which moved the centre of mass by up to 9 mm across the axis.
#   rest_average        the wrist stereo averages the ball's estimates while it rests (the ball only):
#     the target prediction's rest window (velocity_servo.yaml prediction), no number of its own.
#     Chosen on dev builds 3 and 5: each frame's ~2 mm scatter along the sensor's axis drove the
#     resting tip into the held ball; on the flat mouth the mean only lagged (dev build 3).
#   min_depth_fraction  the wrist stereo's (0.25, chosen on the dev build 7, no truth read): a
#     target inside its 0.20-0.40 m range has depth over nearly all of its blob (the ball held in
#     view: 100 % of it in every frame), one beyond it only where the tool in front bleeds its
#     disparity into the target's pixels (the bulls-eye 0.45 m behind the pointer: 6 % of its blob,
#     all of it at the pointer's depth).
trackers:
  ball:     {min_points: 15, depth_window_m: 0.05, center_offset_m: 0.0267,
             stereo: {min_depth_fraction: 0.25, rest_average: true, surface: sphere, radius_m: 0.04, center_offset_m: 0.0}}
  bullseye: {min_points: 15, depth_window_m: 0.15, center_offset_m: -0.004, surface: circle,
             stereo: {min_depth_fraction: 0.25}}
  mouth:    {min_points: 8, depth_window_m: 0.08, center_offset_m: 0.0, stereo: {min_depth_fraction: 0.25, self_filter: true}}
  glove:    {min_points: 15, depth_window_m: 0.20, center_offset_m: 0.0, stereo: {min_depth_fraction: 0.25}}
  palm:     {min_points: 10, depth_window_m: 0.06, center_offset_m: 0.0, stereo: {min_depth_fraction: 0.25}}
  cube:     {min_points: 10, depth_window_m: 0.07, center_offset_m: 0.0115,
             stereo: {center_offset_m: 0.020, min_depth_fraction: 0.25}}
  marker:   {min_points: 15, depth_window_m: 0.06, center_offset_m: 0.0333}
