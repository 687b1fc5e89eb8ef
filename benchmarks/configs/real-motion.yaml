# The benchmark of real styled motion at scale (issue: tracking that holds on real motion).
# Identities are split by seed, motion files by a stable hash of their names (train / val /
# test), and files of a held-out style or content make the "novel" share, which only the
# test_novel split performs. Each identity performs the files of one real style label,
# chained into long performances; its exemplars come from 3 reserved clips of its own.
# Detector noise: the fit to the image front-end's errors (synthetic-calibrated.yaml).
name: rewind-real-motion-v1
splits:
  train: {identities: 320, first_identity_seed: 0, clips_per_identity: 3, clip_frames: 256, motion_share: train}
  val: {identities: 16, first_identity_seed: 100000, clips_per_identity: 2, clip_frames: 196, motion_share: val}
  test: {identities: 30, first_identity_seed: 200000, clips_per_identity: 2, clip_frames: 196, motion_share: test}
  test_novel: {identities: 30, first_identity_seed: 300000, clips_per_identity: 2, clip_frames: 196, motion_share: novel}
  test_long: {identities: 20, first_identity_seed: 200000, clips_per_identity: 1, clip_frames: 1960, first_clip_seed: 1000,
    motion_share: test}
fps: 30.0
mocap_fraction: 0.8
motion_dirs:
- {path: mocap/bandai_namco_1, labels: 'dataset-\d+_(?P<content>[^_]+)_(?P<style>[^_]+)_\d+'}
- {path: mocap/bandai_namco_2, labels: 'dataset-\d+_(?P<content>[^_]+)_(?P<style>[^_]+)_\d+'}
motion_shares: {train: 0.8, val: 0.06, test: 0.14}
novel_styles: [giant, exhausted]
novel_contents: [dance-short, kick, wave-both-hands]
identity_styles: true
exemplar_clips: 3
pose_noise: {drift_m_per_s: 0.004, drift_deg_per_s: 0.1, jitter_m: 0.001, jitter_deg: 0.1}
detector:
  pixel_sigma: 2.452
  edge_sigma: 0.0
  occluded_sigma: 0.253
  dropout: 0.0976
  occluded_dropout: 0.0431
  confidence: 0.7737
  edge_confidence_drop: 0.1488
  occluded_confidence_drop: 0.0042
  confidence_jitter: 0.1785
  hand_sigma_scale: 0.915
  keypoint_dropout: [0.0976, 0.0, 1.0, 1.0, 1.0, 1.0, 0.0, 0.0011, 0.0, 0.0066, 0.0, 0.0, 0.0769, 0.0976,
    0.0, 0.0, 0.0023, 0.0011, 0.0032, 0.0021, 0.0025, 0.0012, 0.0033, 0.0043, 0.0, 0.0019, 0.0019, 0.0027,
    0.0127, 0.0052, 0.0019, 0.0014, 0.0071, 0.0035, 0.0015, 0.0014, 0.0011, 0.0012, 0.0025, 0.0038, 0.0012,
    0.0013, 0.0, 0.0, 0.0, 0.0, 0.0024, 0.0043, 0.0, 0.003, 0.0021, 0.0019, 0.0, 0.0019, 0.0015, 0.0034]
  outlier_rate: 0.0951
  outlier_sigma: 24.86
