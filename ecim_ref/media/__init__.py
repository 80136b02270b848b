"""What a person looks at: rendered rollouts (play, video), their GIF and MP4 writers, the gait in
numbers and contact diagrams, and the exported policy. Not part of the paper's method."""
