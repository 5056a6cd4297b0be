"""The world: pybullet table-top scene, executor, tracker, capture, rendering."""
