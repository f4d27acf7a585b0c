# A 6 m x 4 m room with two posts and a box between the robot and its goal (examples/irsim/run.py).
# collision_mode 'unobstructed' counts collisions without stopping the robot.
world:
  width: 6
  height: 4
  step_time: 0.1
  sample_time: 0.1
  offset: [0, 0]
  collision_mode: 'unobstructed'

robot:
  - kinematics: {name: 'diff'}
    shape: {name: 'circle', radius: 0.105}
    state: [0.6, 2.0, 0.0]
    vel_min: [-0.5, -2.0]
    vel_max: [0.5, 2.0]
    sensors:
      - name: 'lidar2d'
        range_min: 0.0
        range_max: 3.5
        angle_range: 6.283185307179586
        number: 361
        offset: [0.08, 0.0, 0.0]   # the LIDAR 8 cm ahead of the axle
        noise: False

obstacle:
  - shape: {name: 'linestring', vertices: [[0, 0], [6, 0], [6, 4], [0, 4], [0, 0]]}
    state: [0, 0, 0]
  - shape: {name: 'circle', radius: 0.25}
    state: [2.0, 2.08, 0]
  - shape: {name: 'polygon', vertices: [[3.2, 1.75], [3.6, 1.75], [3.6, 2.45], [3.2, 2.45]]}
    state: [0, 0, 0]
  - shape: {name: 'circle', radius: 0.2}
    state: [4.6, 2.1, 0]
