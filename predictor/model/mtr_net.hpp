#pragma once
// The network and its loss (torch). Included only by the model's own .cpp files.

#include <torch/torch.h>

#include <vector>

#include "predictor/model/mtr_config.hpp"
#include "predictor/model/scene_inputs.hpp"

namespace intentloop::mtr {

/// SceneInputs as tensors.
struct Batch {
  torch::Tensor agent_points, agent_valid, map_points, map_valid, token_pose, token_neighbours;
  torch::Tensor target_token, target_context_agents, target_context_polylines, target_speed, intention_points;
  torch::Tensor target_future, target_future_valid, agent_future, agent_future_valid;  // undefined without labels
  std::int64_t agents = 0, polylines = 0;
};
Batch to_batch(const SceneInputs& in);
/// SceneInputs::intention_points as targets x queries x 2.
torch::Tensor intention_point_tensor(const SceneInputs& in);

struct Output {
  std::vector<torch::Tensor> scores;  ///< Per decoder layer: targets x queries (logits).
  /// Per layer: targets x queries x 80 x 7: mu x, mu y (m, target frame), log sigma x,
  /// log sigma y, rho (raw), vx, vy (m/s).
  std::vector<torch::Tensor> trajectories;
  /// When defined (training): each target's positive query, and `trajectories`
  /// hold only its path, targets x 1 x 80 x 7 (see NetImpl::decode).
  torch::Tensor positive;
  torch::Tensor dense;  ///< agents x 80 x 4: x, y, vx, vy in each agent's own frame.
};

/// The scene encoding every target's decoder reads.
struct Encoding {
  torch::Tensor tokens;  ///< tokens x D, after the encoder layers
  torch::Tensor agents;  ///< agents x D, with their dense future fed back
  torch::Tensor dense;   ///< As Output::dense
};

struct LossTerms {
  torch::Tensor total, reg, vel, cls, dense;
};

/// A block of rows (agents, polylines or tokens): [begin, begin + count).
struct Rows {
  std::int64_t begin = 0, count = 0;
};
/// Rows `r` of `t` (along its first dimension); all of them are `t` itself.
torch::Tensor rows_of(const torch::Tensor& t, Rows r);

class NetImpl;

/// The whole model. Build under torch::manual_seed for reproducible weights.
class Net : public torch::nn::ModuleHolder<NetImpl> {
 public:
  using torch::nn::ModuleHolder<NetImpl>::ModuleHolder;
  explicit Net(const MtrModelConfig& config);
};

class NetImpl : public torch::nn::Module {
 public:
  explicit NetImpl(const MtrModelConfig& config);
  /// `positive`: as decode's.
  Output forward(const Batch& batch, const torch::Tensor& positive = {});
  Encoding encode(const Batch& batch);
  /// Targets [begin, begin + count) decoded against `encoding` (no dense output).
  /// With `positive` (the count targets' positive queries, for training), each
  /// layer's trajectories are only the positive query's path: the only one the
  /// loss reads, and the only one that carries gradients. The others still steer
  /// the next layer; the values are those of the full decode.
  Output decode(const Encoding& encoding, const Batch& batch, std::int64_t begin, std::int64_t count,
                const torch::Tensor& positive = {});

  // encode() in stages over blocks of rows, so that two replicas can share one
  // encoding, each computing half of every stage's rows (training, MODEL.md).
  // encode() is these stages with all rows.

  /// Token embeddings of the agents and polylines in the blocks (undefined for an empty block).
  std::pair<torch::Tensor, torch::Tensor> embed_tokens(const Batch& batch, Rows agents, Rows polylines);
  /// The embedding of each token's neighbours' poses in its frame, for the token rows: rows x K x D.
  torch::Tensor neighbour_poses(const Batch& batch, Rows tokens);
  /// Encoder layer `layer` for the token rows, reading every token of `tokens` (N x D): rows x D.
  /// `poses`: neighbour_poses of the same rows.
  torch::Tensor encoder_layer(int layer, const torch::Tensor& tokens, const Batch& batch, const torch::Tensor& poses, Rows rows);
  /// The agent rows' dense future from the encoded tokens, and their features with it fed back:
  /// (agents x D, as Encoding::agents; agents x 80 x 4, as Encoding::dense).
  std::pair<torch::Tensor, torch::Tensor> dense_future(const torch::Tensor& tokens, const Batch& batch, Rows agents);
  const MtrModelConfig& config() const { return config_; }

 private:
  struct Parts;
  MtrModelConfig config_;
  std::shared_ptr<Parts> parts_;
};

/// MTR's loss (mtr-and-womd-metrics.md 1.5): per layer the positive query's GMM
/// NLL and velocity L1 summed over valid steps plus cross-entropy over the
/// queries, averaged over targets and layers; plus the dense future loss (zero
/// when `out` has no dense output). `target_share` scales the target terms: a
/// slice of a step's targets (target_slice) weighs its share of them.
LossTerms loss(const Output& out, const Batch& batch, const MtrTrainConfig& weights, double target_share = 1.0);

/// The dense future loss: L1 over x, y, vx, vy and valid steps, summed per
/// agent and averaged over agents with any valid step.
torch::Tensor dense_loss(const torch::Tensor& dense, const Batch& batch);
/// Its share from the agent rows `agents` (`dense`: theirs only): the shares of
/// blocks that cover the agents sum to dense_loss.
torch::Tensor dense_loss(const torch::Tensor& dense, const Batch& batch, Rows agents);

/// The batch with only targets [begin, begin + count): what decode(..., begin,
/// count) answers, for its loss. The scene's tensors are shared, not copied.
Batch target_slice(const Batch& batch, std::int64_t begin, std::int64_t count);

/// The positive query of each target: the intention point nearest (L2) to the
/// ground-truth endpoint (the last valid future step; the origin if none).
torch::Tensor positive_queries(const torch::Tensor& intention_points, const torch::Tensor& future, const torch::Tensor& valid);

/// Per-step NLL of a bivariate Gaussian (log 2 pi dropped) with MTR's clamps.
torch::Tensor gaussian_nll(const torch::Tensor& traj7, const torch::Tensor& gt_xy);

/// The anchor path of each intention point (targets x queries x 80 x 2): a
/// quadratic Bezier from the agent along its heading to the point, driven from
/// the current speed with the constant acceleration (clamped to [-5, 3] m/s^2)
/// that covers its length in 8 s.
torch::Tensor anchor_paths(const torch::Tensor& points, const torch::Tensor& speed_mps);

}  // namespace intentloop::mtr
