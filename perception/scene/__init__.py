"""Indoor scene (room) classification: BoVW + spatial pyramids on colour and depth images,
3D spatial pyramids and global 3D descriptors on point clouds, descriptor combination
(DLC/CLC) and calibrated classifiers (thesis chapter 3)."""
