# The synthetic benchmark: a ColossusEgo-like world (paper Sec. 4.1) split by identity.
# The paper has 500 identities (20 val, 30 test); these counts fit a 2-core CPU.
# Build it with:  rewind synth dataset --out data/synthetic --config benchmarks/configs/synthetic.yaml
name: rewind-synthetic-v1
fps: 30.0
splits:
  train: {identities: 120, first_identity_seed: 0, clips_per_identity: 4, clip_frames: 300}
  val: {identities: 10, first_identity_seed: 100000, clips_per_identity: 2, clip_frames: 196}
  # test sequences are multiples of 196 frames (paper Sec. 4.2)
  test: {identities: 20, first_identity_seed: 200000, clips_per_identity: 2, clip_frames: 196}
  # the same test identities in 10 x 196-frame sequences, for length generalisation
  test_long: {identities: 20, first_identity_seed: 200000, clips_per_identity: 1, clip_frames: 1960,
              first_clip_seed: 1000, sources: [procedural]}
# share of clips from motion capture (BVH, or ASF/AMC), drawn from the files of the
# motion_dirs under REWIND_DATA (default ../shared/data); clips fall back to the
# procedural source without them. `labels` gives each file's style and content: a regex
# with named groups matched on the file name, or "json" for a NAME.json beside each file.
mocap_fraction: 0.5
motion_dirs:
  - {path: mocap/bandai_namco_1, labels: 'dataset-\d+_(?P<content>[^_]+)_(?P<style>[^_]+)_\d+'}
render: false
pose_noise: {drift_m_per_s: 0.004, drift_deg_per_s: 0.1, jitter_m: 0.001, jitter_deg: 0.1}
detector: {pixel_sigma: 1.0, edge_sigma: 2.5, occluded_sigma: 6.0, dropout: 0.02, occluded_dropout: 0.35,
           confidence: 0.95, edge_confidence_drop: 0.35, occluded_confidence_drop: 0.5, confidence_jitter: 0.05}
shard_clips: 32
