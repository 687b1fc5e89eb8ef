"""Image front-ends: heatmap networks that turn pixels into 2D keypoints with confidences
(and, for enrolment photos, the person's relative depth and mask). Used by `tracker`
(egocentric stereo frames) and `enroll` (photos); depends on `body` only, and on
`synth` for its training data."""
