# rewind-synthetic-v1 with its detector noise fitted to the ego network's errors, written by
# rewind vision calibrate --model vision/checkpoints/ego.pt --data data/frames/ego-val --config benchmarks/configs/synthetic.yaml --out-config benchmarks/configs/synthetic-calibrated.yaml --train-clips 2
name: rewind-synthetic-v1-calibrated
splits:
  train:
    identities: 120
    first_identity_seed: 0
    clips_per_identity: 2
    clip_frames: 300
    first_clip_seed: 0
    sources:
    - procedural
    - mocap
  val:
    identities: 10
    first_identity_seed: 100000
    clips_per_identity: 2
    clip_frames: 196
    first_clip_seed: 0
    sources:
    - procedural
    - mocap
  test:
    identities: 20
    first_identity_seed: 200000
    clips_per_identity: 2
    clip_frames: 196
    first_clip_seed: 0
    sources:
    - procedural
    - mocap
  test_long:
    identities: 20
    first_identity_seed: 200000
    clips_per_identity: 1
    clip_frames: 1960
    first_clip_seed: 1000
    sources:
    - procedural
fps: 30.0
mocap_fraction: 0.5
motion_dirs:
- path: mocap/bandai_namco_1
  labels: dataset-\d+_(?P<content>[^_]+)_(?P<style>[^_]+)_\d+
render: false
pose_noise:
  drift_m_per_s: 0.004
  drift_deg_per_s: 0.1
  jitter_m: 0.001
  jitter_deg: 0.1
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
  keypoint_dropout:
  - 0.0976
  - 0.0
  - 1.0
  - 1.0
  - 1.0
  - 1.0
  - 0.0
  - 0.0011
  - 0.0
  - 0.0066
  - 0.0
  - 0.0
  - 0.0769
  - 0.0976
  - 0.0
  - 0.0
  - 0.0023
  - 0.0011
  - 0.0032
  - 0.0021
  - 0.0025
  - 0.0012
  - 0.0033
  - 0.0043
  - 0.0
  - 0.0019
  - 0.0019
  - 0.0027
  - 0.0127
  - 0.0052
  - 0.0019
  - 0.0014
  - 0.0071
  - 0.0035
  - 0.0015
  - 0.0014
  - 0.0011
  - 0.0012
  - 0.0025
  - 0.0038
  - 0.0012
  - 0.0013
  - 0.0
  - 0.0
  - 0.0
  - 0.0
  - 0.0024
  - 0.0043
  - 0.0
  - 0.003
  - 0.0021
  - 0.0019
  - 0.0
  - 0.0019
  - 0.0015
  - 0.0034
  outlier_rate: 0.0951
  outlier_sigma: 24.86
shard_clips: 32
