%YAML:1.0
---
image_width:  Àœıimage_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 600., 0., 319.5, 0., 610., 239.5, 0., 0., 1. ]
distortion_coeff1.0mage_heiicients: !!opencv-matrix
   rows: 2
   cols: 5
   dt: d
   data: [ 0.1, 0., 0., 0., 0. ]
