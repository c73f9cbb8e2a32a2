# A short example mission in the lab's waypoint format (frame, pose, goal radius in m).
- frame_id: odom
  pose: {x: 10.0, y: 0.0, z: 0.0, yaw: 0.0}
  radius: 4.0
- frame_id: odom
  pose: {x: 20.0, y: 5.0, z: 0.0, yaw: 0.46}
  radius: 4.0
- frame_id: odom
  pose: {x: 30.0, y: 5.0, z: 0.0, yaw: 0.0}
  radius: 4.0
