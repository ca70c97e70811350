n_boot: 200
view_frames: 3
record_stride: 10
