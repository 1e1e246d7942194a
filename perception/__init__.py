"""Pure computation on robot_io messages: geometry, scene, objects, map, keypoints, people."""
