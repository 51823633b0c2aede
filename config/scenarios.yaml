# Scenarios: the tool mounted, the props in the cell, the target the servo goes to, where the
# arm starts and what the demonstrator does. Positions in m (world), joint angles in rad.
defaults:
  home_q: [-0.977, -0.422, -2.047, -0.672, -0.594, -1.571]   # tip at (-0.15, 0, 0.60), pointing +x
scenarios:
  idle:
    doc: The cell at rest; the ball held still in view of every sensor.
    tool: touch
    props: [ball]
    target: ball
    demonstrator: {waypoints: [[0.15, 0.0, 0.60]], speed: 0.1, pause: 1.0}
  ball:
    doc: Ball touching (the paper's Table I); the demonstrator holds the ball at 22 waypoints.
    tool: touch
    props: [ball]
    target: ball
    demonstrator:
      speed: 0.15
      pause: 8.0
      # 8 corners, 6 face centres and the midpoints of the 4 width edges and 4 height edges of a
      # box 1.0 m wide (y), 0.5 m high (z), 0.5 m deep (x), centred at (0.15, 0, 0.60).
      waypoints:
        - [-0.10, -0.50, 0.35]
        - [-0.10, 0.00, 0.35]
        - [-0.10, 0.50, 0.35]
        - [-0.10, 0.50, 0.60]
        - [-0.10, 0.00, 0.60]
        - [-0.10, -0.50, 0.60]
        - [-0.10, -0.50, 0.85]
        - [-0.10, 0.00, 0.85]
        - [-0.10, 0.50, 0.85]
        - [0.40, 0.00, 0.85]
        - [0.15, 0.00, 0.85]
        - [0.15, -0.50, 0.60]
        - [0.15, 0.50, 0.60]
        - [0.15, 0.00, 0.35]
        - [0.40, 0.50, 0.35]
        - [0.40, 0.00, 0.35]
        - [0.40, -0.50, 0.35]
        - [0.40, -0.50, 0.60]
        - [0.40, 0.00, 0.60]
        - [0.40, 0.50, 0.60]
        - [0.40, 0.50, 0.85]
        - [0.40, -0.50, 0.85]
