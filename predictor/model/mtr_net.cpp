#include "predictor/model/mtr_net.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace intentloop::mtr {

namespace nn = torch::nn;
using torch::Tensor;
namespace ix = torch::indexing;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kTrajectoryOutputs = 7;  // mu x, mu y, log sigma x, log sigma y, rho, vx, vy
// MTR's clamps: sigma in [0.2 m, e^5 m], |rho| <= 0.5.
constexpr double kLogSigmaMin = -1.609, kLogSigmaMax = 5.0, kRhoMax = 0.5;
// Waypoints (future indices) a query's map collection looks around.
const std::vector<std::int64_t> kWaypointSteps = {19, 39, 59, 79};  // ends at the last step: the next layer's endpoint

// Linear -> LayerNorm -> ReLU per hidden size, a plain Linear last.
nn::Sequential mlp(const std::vector<int>& sizes) {
  nn::Sequential s;
  for (std::size_t i = 0; i + 1 < sizes.size(); ++i) {
    s->push_back(nn::Linear(sizes[i], sizes[i + 1]));
    if (i + 2 < sizes.size()) {
      s->push_back(nn::LayerNorm(nn::LayerNormOptions({sizes[i + 1]})));
      s->push_back(nn::ReLU());
    }
  }
  return s;
}

Tensor masked_max(const Tensor& h, const Tensor& valid) {  // h: B x L x H, valid: B x L (bool)
  const Tensor filled = h.masked_fill(valid.logical_not().unsqueeze(-1), -1e9);
  const Tensor m = std::get<0>(filled.max(1));
  return torch::where(valid.any(1, true), m, torch::zeros_like(m));
}

// Sine embedding of (x, y) in metres, DAB-DETR style as MTR: d/2 channels per coordinate.
Tensor sine_embed(const Tensor& xy, int d) {
  const int half = d / 2;
  const Tensor i = torch::arange(half / 2, xy.options());
  const Tensor freq = torch::pow(10000.0, -2.0 * i / half) * (2.0 * kPi);
  auto one = [&](const Tensor& c) {
    const Tensor a = c.unsqueeze(-1) * freq;
    return torch::cat({a.sin(), a.cos()}, -1);
  };
  return torch::cat({one(xy.select(-1, 1)), one(xy.select(-1, 0))}, -1);
}

// Pose j in the frame of pose i (both ... x 3: x, y, heading): dx, dy (/scale), cos, sin of the heading difference.
Tensor relative_pose(const Tensor& pi, const Tensor& pj, double scale) {
  const Tensor d = pj.narrow(-1, 0, 2) - pi.narrow(-1, 0, 2);
  const Tensor c = pi.select(-1, 2).cos(), s = pi.select(-1, 2).sin();
  const Tensor dx = (c * d.select(-1, 0) + s * d.select(-1, 1)) / scale;
  const Tensor dy = (-s * d.select(-1, 0) + c * d.select(-1, 1)) / scale;
  const Tensor dh = pj.select(-1, 2) - pi.select(-1, 2);
  return torch::stack({dx, dy, dh.cos(), dh.sin()}, -1);
}

// Rows of `table` (N x D) at `index` (any shape, -1 = pad), padded rows zero.
Tensor gather_rows(const Tensor& table, const Tensor& index) {
  const Tensor flat = index.reshape({-1}).clamp_min(0);
  std::vector<std::int64_t> shape(index.sizes().begin(), index.sizes().end());
  shape.push_back(table.size(1));
  return table.index_select(0, flat).view(shape);
}

struct PointNetImpl : nn::Module {
  nn::Sequential pre{nullptr}, post{nullptr}, out{nullptr};
  PointNetImpl(int in, int hidden, int d) {
    pre = register_module("pre", mlp({in, hidden, hidden}));
    post = register_module("post", mlp({2 * hidden, hidden, hidden}));
    out = register_module("out", mlp({hidden, hidden, d}));
  }
  Tensor forward(const Tensor& x, const Tensor& valid) {
    const Tensor mask = valid.unsqueeze(-1).to(x.dtype());
    Tensor h = pre->forward(x) * mask;
    const Tensor pooled = masked_max(h, valid);
    h = post->forward(torch::cat({h, pooled.unsqueeze(1).expand_as(h)}, -1)) * mask;
    return out->forward(masked_max(h, valid));
  }
};
TORCH_MODULE(PointNet);

struct AttentionImpl : nn::Module {
  nn::Linear q{nullptr}, k{nullptr}, v{nullptr}, o{nullptr};
  int heads;
  AttentionImpl(int d, int heads_) : heads(heads_) {
    q = register_module("q", nn::Linear(d, d));
    k = register_module("k", nn::Linear(d, d));
    v = register_module("v", nn::Linear(d, d));
    o = register_module("o", nn::Linear(d, d));
  }
  // query: B x Lq x D, key/value: B x Lk x D, mask (bool, true = attend): B x Lk,
  // B x Lq x Lk (multi-query only), or undefined.
  Tensor forward(const Tensor& query, const Tensor& key, const Tensor& value, const Tensor& mask = {}) {
    return attend(query, k->forward(key), v->forward(value), mask);
  }
  // The same with keys and values already projected (k, v): a table can be
  // projected once and its rows gathered per query, instead of projecting each gathered copy.
  Tensor attend(const Tensor& query, const Tensor& keys, const Tensor& values, const Tensor& mask = {}) {
    const auto B = query.size(0), Lq = query.size(1), Lk = keys.size(1), D = query.size(2), dh = D / heads;
    const Tensor Q = q->forward(query).view({B, Lq, heads, dh}).transpose(1, 2);
    const Tensor K = keys.reshape({B, Lk, heads, dh}).transpose(1, 2);
    const Tensor V = values.reshape({B, Lk, heads, dh}).transpose(1, 2);
    const double norm = 1.0 / std::sqrt(static_cast<double>(dh));
    if (Lq == 1) {
      // One query per row (local attention): products and sums beat many tiny matrix products.
      Tensor logits = (Q * K).sum(-1) * norm;  // B x heads x Lk
      if (mask.defined()) logits = logits.masked_fill(mask.logical_not().view({B, 1, Lk}), -1e9);
      const Tensor att = (torch::softmax(logits, -1).unsqueeze(-1) * V).sum(-2);  // B x heads x dh
      return o->forward(att.reshape({B, 1, D}));
    }
    Tensor logits = torch::matmul(Q, K.transpose(-1, -2)) * norm;
    if (mask.defined()) {
      const Tensor blocked = mask.dim() == 3 ? mask.logical_not().view({B, 1, Lq, Lk}) : mask.logical_not().view({B, 1, 1, Lk});
      logits = logits.masked_fill(blocked, -1e9);
    }
    const Tensor att = torch::matmul(torch::softmax(logits, -1), V);
    return o->forward(att.transpose(1, 2).reshape({B, Lq, D}));
  }
};
TORCH_MODULE(Attention);

// Post-norm local self-attention over each token's nearest tokens. Keys and
// values are the neighbour's projections plus an embedding of its pose relative
// to the token (HPTR-style), so the encoding does not depend on a scene frame.
struct EncoderLayerImpl : nn::Module {
  Attention attn{nullptr};
  nn::Sequential ffn{nullptr};
  nn::LayerNorm ln1{nullptr}, ln2{nullptr};
  EncoderLayerImpl(int d, int heads, int ffn_mult) {
    attn = register_module("attn", Attention(d, heads));
    ffn = register_module("ffn", mlp({d, d * ffn_mult, d}));
    ln1 = register_module("ln1", nn::LayerNorm(nn::LayerNormOptions({d})));
    ln2 = register_module("ln2", nn::LayerNorm(nn::LayerNormOptions({d})));
  }
  // The rows `query` of all tokens `x`, with their neighbours (indices into x)
  // and the embedding of the neighbours' poses.
  Tensor forward(const Tensor& x, const Tensor& query, const Tensor& neighbours, const Tensor& mask, const Tensor& relative) {
    const Tensor keys = gather_rows(attn->k->forward(x), neighbours) + relative;
    const Tensor values = gather_rows(attn->v->forward(x), neighbours) + relative;
    const Tensor a = attn->attend(query.unsqueeze(1), keys, values, mask).squeeze(1);
    const Tensor h = ln1->forward(query + a);
    return ln2->forward(h + ffn->forward(h));
  }
};
TORCH_MODULE(EncoderLayer);

struct DecoderLayerImpl : nn::Module {
  Attention self_attn{nullptr}, agent_attn{nullptr}, map_attn{nullptr};
  nn::Sequential dynamic_query{nullptr}, fuse{nullptr}, ffn{nullptr}, score{nullptr}, trajectory{nullptr};
  nn::LayerNorm ln1{nullptr}, ln2{nullptr}, ln3{nullptr};
  DecoderLayerImpl(int d, int heads, int ffn_mult, int control_steps) {
    self_attn = register_module("self_attn", Attention(d, heads));
    agent_attn = register_module("agent_attn", Attention(d, heads));
    map_attn = register_module("map_attn", Attention(d, heads));
    dynamic_query = register_module("dynamic_query", mlp({d, d, d}));
    fuse = register_module("fuse", mlp({3 * d, d}));
    ffn = register_module("ffn", mlp({d, d * ffn_mult, d}));
    score = register_module("score", mlp({d, d, 1}));
    trajectory = register_module("trajectory", mlp({d, d, control_steps * kTrajectoryOutputs}));
    ln1 = register_module("ln1", nn::LayerNorm(nn::LayerNormOptions({d})));
    ln2 = register_module("ln2", nn::LayerNorm(nn::LayerNormOptions({d})));
    ln3 = register_module("ln3", nn::LayerNorm(nn::LayerNormOptions({d})));
  }
};
TORCH_MODULE(DecoderLayer);

}  // namespace

struct NetImpl::Parts {
  PointNet agent_net{nullptr}, map_net{nullptr};
  nn::Sequential encoder_relative{nullptr}, dense_head{nullptr}, dense_future{nullptr}, dense_fuse{nullptr};
  nn::Sequential context_agent_pose{nullptr}, context_map_pose{nullptr}, intention_query{nullptr};
  std::vector<EncoderLayer> encoder;
  std::vector<DecoderLayer> decoder;
  Tensor interpolation;  // 80 x (control steps + 1): the 10 Hz steps from the control steps and t = 0
};

namespace {

// Linear interpolation of the 10 Hz steps from control points every `every`
// steps, with row 0 standing for t = 0.
Tensor interpolation_matrix(int every) {
  const int controls = kFutureSteps / every;
  Tensor w = torch::zeros({kFutureSteps, controls + 1});
  for (int k = 1; k <= kFutureSteps; ++k) {
    const int lo = k / every;
    const double frac = static_cast<double>(k % every) / every;
    w[k - 1][lo] = 1.0 - frac;
    if (frac > 0) w[k - 1][lo + 1] = frac;
  }
  return w;
}

}  // namespace

Net::Net(const MtrModelConfig& config) : ModuleHolder(std::make_shared<NetImpl>(config)) {}

NetImpl::NetImpl(const MtrModelConfig& c) : config_(c), parts_(std::make_shared<Parts>()) {
  const int d = c.d_model;
  Parts& p = *parts_;
  p.agent_net = register_module("agent_net", PointNet(kAgentFeatures, c.agent_hidden, d));
  p.map_net = register_module("map_net", PointNet(kMapFeatures, c.map_hidden, d));
  p.encoder_relative = register_module("encoder_relative", mlp({4, d / 2, d}));
  for (int l = 0; l < c.encoder_layers; ++l) {
    p.encoder.push_back(register_module("encoder" + std::to_string(l), EncoderLayer(d, c.heads, c.ffn_multiplier)));
  }
  p.dense_head = register_module("dense_head", mlp({d, d, kFutureSteps * kFutureFeatures}));
  p.dense_future = register_module("dense_future", mlp({kFutureSteps * kFutureFeatures, d, d}));
  p.dense_fuse = register_module("dense_fuse", mlp({2 * d, d, d}));
  p.context_agent_pose = register_module("context_agent_pose", mlp({4, d, d}));
  p.context_map_pose = register_module("context_map_pose", mlp({4, d, d}));
  p.intention_query = register_module("intention_query", mlp({d, d, d}));
  p.interpolation = register_buffer("interpolation", interpolation_matrix(c.output_every_steps));
  for (int l = 0; l < c.decoder_layers; ++l) {
    p.decoder.push_back(register_module("decoder" + std::to_string(l), DecoderLayer(d, c.heads, c.ffn_multiplier, kFutureSteps / c.output_every_steps)));
  }
}

namespace {

Tensor scaled_pose(const Tensor& relative, double scale) {
  return torch::cat({relative.narrow(-1, 0, 2) / scale, relative.narrow(-1, 2, 2)}, -1);
}

// The token pose of every index row, and each relative to `frame` (rows x 3), in metres.
Tensor relative_to(const Tensor& frame, const Tensor& token_pose, const Tensor& index) {
  const Tensor pose = gather_rows(token_pose, index);
  std::vector<std::int64_t> shape(pose.sizes().begin(), pose.sizes().end());
  Tensor f = frame;
  while (f.dim() < pose.dim()) f = f.unsqueeze(1);
  return relative_pose(f.expand(shape), pose, 1.0);
}

// The dynamic map collection's choice: per query (waypoints T x Q x W x 2), the
// `k` valid candidates (map_xy T x Km x 2, valid T x Km) nearest to any of its
// waypoints, as a T x Q x Km mask. Ties go to the lower index.
Tensor nearest_candidates(const Tensor& waypoints, const Tensor& map_xy, const Tensor& valid, std::int64_t k) {
  const Tensor w = waypoints.contiguous(), m = map_xy.contiguous();
  const Tensor ok = valid.contiguous();
  const std::int64_t T = w.size(0), Q = w.size(1), W = w.size(2), Km = m.size(1);
  Tensor out = torch::zeros({T, Q, Km}, torch::kBool);
  const float* wp = w.data_ptr<float>();
  const float* mp = m.data_ptr<float>();
  const bool* vp = ok.data_ptr<bool>();
  bool* op = out.data_ptr<bool>();
  at::parallel_for(0, T * Q, 64, [&](std::int64_t begin, std::int64_t end) {
    std::vector<std::pair<float, std::int64_t>> d;
    for (std::int64_t tq = begin; tq < end; ++tq) {
      const std::int64_t t = tq / Q;
      d.clear();
      for (std::int64_t j = 0; j < Km; ++j) {
        if (!vp[t * Km + j]) continue;
        const float mx = mp[(t * Km + j) * 2], my = mp[(t * Km + j) * 2 + 1];
        float best = std::numeric_limits<float>::infinity();
        for (std::int64_t i = 0; i < W; ++i) {
          const float dx = wp[(tq * W + i) * 2] - mx, dy = wp[(tq * W + i) * 2 + 1] - my;
          best = std::min(best, dx * dx + dy * dy);
        }
        d.emplace_back(best, j);
      }
      const auto n = std::min<std::size_t>(static_cast<std::size_t>(k), d.size());
      // The n smallest (distance, index) pairs: a set, so selecting beats sorting.
      if (n < d.size()) std::nth_element(d.begin(), d.begin() + static_cast<std::ptrdiff_t>(n), d.end());
      for (std::size_t i = 0; i < n; ++i) op[tq * Km + d[i].second] = true;
    }
  });
  return out;
}

// Control points (targets x queries x C x K, every few steps) after the t = 0
// row `start` (targets x queries x 1 x K), interpolated at the steps whose rows
// of the interpolation matrix `rows` holds: targets x queries x S x K.
Tensor interpolate_controls(const Tensor& start, const Tensor& controls, const Tensor& rows) {
  const std::int64_t T = controls.size(0), Q = controls.size(1), K = controls.size(3);
  const Tensor all = torch::cat({start, controls}, 2).transpose(2, 3);  // T x Q x K x (C + 1), one matrix product below
  return torch::matmul(all.reshape({-1, all.size(3)}), rows.t()).view({T, Q, K, rows.size(0)}).transpose(2, 3);
}

// Each query's path (... x 80 x 7) from its content (... x D): the control
// points every few steps, interpolated to 10 Hz, plus the anchor path if any.
Tensor query_trajectories(DecoderLayerImpl& layer, const Tensor& interpolation, const MtrModelConfig& c, const Tensor& content,
                          const Tensor& anchor) {
  const std::int64_t T = content.size(0), Q = content.size(1);
  const Tensor controls = layer.trajectory->forward(content).view({T, Q, -1, kTrajectoryOutputs});
  // At t = 0 the offset is zero; the other channels hold their first value.
  const Tensor start = torch::cat({torch::zeros({T, Q, 1, 2}), controls.narrow(2, 0, 1).narrow(-1, 2, kTrajectoryOutputs - 2)}, -1);
  const Tensor raw = interpolate_controls(start, controls, interpolation);
  Tensor mu = raw.narrow(-1, 0, 2) * c.position_scale_m;
  if (anchor.defined()) mu = mu + anchor;
  return torch::cat({mu, raw.narrow(-1, 2, 3), raw.narrow(-1, 5, 2) * c.speed_scale_mps}, -1);
}

// The same paths' positions (... x S x 2, m) at the S steps whose rows of the
// interpolation matrix `rows` holds, `anchor` at those steps.
Tensor query_positions(DecoderLayerImpl& layer, const Tensor& rows, double position_scale_m, const Tensor& content, const Tensor& anchor) {
  const std::int64_t T = content.size(0), Q = content.size(1);
  const Tensor controls = layer.trajectory->forward(content).view({T, Q, -1, kTrajectoryOutputs}).narrow(-1, 0, 2);
  const Tensor mu = interpolate_controls(torch::zeros({T, Q, 1, 2}), controls, rows) * position_scale_m;
  return anchor.defined() ? mu + anchor : mu;
}

}  // namespace

// All rows are the tensor itself, not a view: the one-replica graph, and so
// its gradients' rounding, stays what it was before the stages were split.
Tensor rows_of(const Tensor& t, Rows r) { return r.begin == 0 && r.count == t.size(0) ? t : t.narrow(0, r.begin, r.count); }

Encoding NetImpl::encode(const Batch& b) {
  // Scene encoding, once for all targets: every token in its own frame.
  const Rows agents{0, b.agents}, tokens{0, b.agents + b.polylines};
  const auto [agent_tokens, map_tokens] = embed_tokens(b, agents, {0, b.polylines});
  Tensor x = map_tokens.defined() ? torch::cat({agent_tokens, map_tokens}, 0) : agent_tokens;
  const Tensor poses = neighbour_poses(b, tokens);
  for (int l = 0; l < config_.encoder_layers; ++l) x = encoder_layer(l, x, b, poses, tokens);
  Encoding e;
  e.tokens = x;
  std::tie(e.agents, e.dense) = dense_future(x, b, agents);
  return e;
}

std::pair<Tensor, Tensor> NetImpl::embed_tokens(const Batch& b, Rows agents, Rows polylines) {
  Parts& p = *parts_;
  std::pair<Tensor, Tensor> out;
  if (agents.count > 0) out.first = p.agent_net->forward(rows_of(b.agent_points, agents), rows_of(b.agent_valid, agents));
  if (polylines.count > 0) out.second = p.map_net->forward(rows_of(b.map_points, polylines), rows_of(b.map_valid, polylines));
  return out;
}

Tensor NetImpl::neighbour_poses(const Batch& b, Rows tokens) {
  const Tensor relative = relative_to(rows_of(b.token_pose, tokens), b.token_pose, rows_of(b.token_neighbours, tokens));
  return parts_->encoder_relative->forward(scaled_pose(relative, config_.position_scale_m));
}

Tensor NetImpl::encoder_layer(int layer, const Tensor& tokens, const Batch& b, const Tensor& poses, Rows rows) {
  const Tensor neighbours = rows_of(b.token_neighbours, rows);
  return parts_->encoder[static_cast<std::size_t>(layer)]->forward(tokens, rows_of(tokens, rows), neighbours, neighbours.ge(0), poses);
}

std::pair<Tensor, Tensor> NetImpl::dense_future(const Tensor& tokens, const Batch& b, Rows agents) {
  // Constant velocity plus a learned offset, fed back into the agents' features.
  const MtrModelConfig& c = config_;
  Parts& p = *parts_;
  const std::int64_t A = agents.count;
  const double scale = c.position_scale_m;
  const Tensor features = rows_of(tokens, agents);  // agents are the first tokens
  const Tensor v0 = rows_of(b.agent_points, agents).select(1, kHistorySteps - 1).narrow(-1, 4, 2) * c.speed_scale_mps;
  const Tensor t = torch::arange(1, kFutureSteps + 1, tokens.options()) * kStepLength_s;
  const Tensor dense_raw = p.dense_head->forward(features).view({A, kFutureSteps, kFutureFeatures});
  Tensor dense = torch::cat({v0.unsqueeze(1) * t.view({1, -1, 1}) + dense_raw.narrow(-1, 0, 2) * scale,
                             v0.unsqueeze(1) + dense_raw.narrow(-1, 2, 2) * c.speed_scale_mps},
                            -1);
  const Tensor dense_in = torch::cat({dense.narrow(-1, 0, 2) / scale, dense.narrow(-1, 2, 2) / c.speed_scale_mps}, -1);
  Tensor fused = p.dense_fuse->forward(torch::cat({features, p.dense_future->forward(dense_in.view({A, -1}))}, -1));
  return {std::move(fused), std::move(dense)};
}

Output NetImpl::decode(const Encoding& e, const Batch& b, std::int64_t begin, std::int64_t T, const Tensor& positive) {
  const MtrModelConfig& c = config_;
  Parts& p = *parts_;
  const std::int64_t Q = b.intention_points.size(1), D = c.d_model;
  const double scale = c.position_scale_m;
  const Tensor target_token = b.target_token.narrow(0, begin, T);
  const Tensor context_agent_index = b.target_context_agents.narrow(0, begin, T);
  const Tensor context_map_index = b.target_context_polylines.narrow(0, begin, T);
  const Tensor points_in = b.intention_points.narrow(0, begin, T);
  const Tensor speed = b.target_speed.narrow(0, begin, T);
  Output out;
  // Each target's context, with the tokens' poses in its frame.
  const Tensor target_pose = b.token_pose.index_select(0, target_token);
  const Tensor agent_mask = context_agent_index.ge(0);
  const Tensor context_agents = gather_rows(e.agents, context_agent_index) +
      p.context_agent_pose->forward(scaled_pose(relative_to(target_pose, b.token_pose, context_agent_index), scale));
  const Tensor map_mask = context_map_index.ge(0);
  const Tensor map_relative = relative_to(target_pose, b.token_pose, context_map_index);
  const Tensor context_map = gather_rows(e.tokens, context_map_index) + p.context_map_pose->forward(scaled_pose(map_relative, scale));
  const Tensor map_xy = map_relative.narrow(-1, 0, 2);
  const std::int64_t Km = map_xy.size(1), kq = std::min<std::int64_t>(c.query_polylines, Km);

  // One query pair per intention point.
  const Tensor center = e.agents.index_select(0, target_token).unsqueeze(1).expand({T, Q, D});
  const Tensor& points = points_in;
  const Tensor query_pos = p.intention_query->forward(sine_embed(points, static_cast<int>(D)));
  const Tensor waypoint_steps = torch::tensor(kWaypointSteps, torch::kLong);
  const Tensor waypoint_rows = p.interpolation.index_select(0, waypoint_steps);
  Tensor anchor, anchor_waypoints, waypoints;
  if (c.anchored_output) {
    anchor = anchor_paths(points, speed);
    anchor_waypoints = anchor.index_select(2, waypoint_steps);
    waypoints = anchor_waypoints;
  } else {
    waypoints = points.unsqueeze(2) * torch::tensor({0.25f, 0.5f, 0.75f, 1.0f}).view({1, 1, 4, 1});
  }
  Tensor dynamic_center = points;
  Tensor content = torch::zeros_like(query_pos);
  for (DecoderLayer& layer : p.decoder) {
    const Tensor dq = layer->dynamic_query->forward(sine_embed(dynamic_center, static_cast<int>(D)));
    const Tensor qk = content + query_pos;
    content = layer->ln1->forward(content + layer->self_attn->forward(qk, qk, content));
    const Tensor a = layer->agent_attn->forward(content + dq, context_agents, context_agents, agent_mask);
    // Dynamic map collection: each query attends to the candidates nearest to
    // its predicted path. As a mask over all of the target's candidates, so the
    // attention is one batched matrix product rather than a gather per query.
    const Tensor collected = nearest_candidates(waypoints.detach(), map_xy, map_mask, kq);
    const Tensor m = layer->map_attn->forward(content + dq, context_map, context_map, collected) *
                     collected.any(-1, true).to(content.dtype());
    content = layer->ln2->forward(content + layer->fuse->forward(torch::cat({center, a, m}, -1)));
    content = layer->ln3->forward(content + layer->ffn->forward(content));
    out.scores.push_back(layer->score->forward(content).squeeze(-1));
    if (positive.defined()) {
      // Training: the loss reads only the positive query's path, so only that
      // one is built, with gradients; the rest need only their waypoints, to
      // steer the next layer, and no graph.
      const Tensor rows = torch::arange(T, torch::kLong);
      out.trajectories.push_back(query_trajectories(*layer, p.interpolation, c, content.index({rows, positive}).unsqueeze(1),
                                                    anchor.defined() ? anchor.index({rows, positive}).unsqueeze(1) : anchor));
      torch::NoGradGuard no_grad;
      waypoints = query_positions(*layer, waypoint_rows, scale, content, anchor_waypoints);
    } else {
      out.trajectories.push_back(query_trajectories(*layer, p.interpolation, c, content, anchor));
      waypoints = out.trajectories.back().narrow(-1, 0, 2).index_select(2, waypoint_steps).detach();
    }
    dynamic_center = waypoints.select(2, -1);  // the endpoint: kWaypointSteps ends at the last step
  }
  out.positive = positive;
  return out;
}

Output NetImpl::forward(const Batch& b, const Tensor& positive) {
  const Encoding e = encode(b);
  Output out = decode(e, b, 0, b.target_token.size(0), positive);
  out.dense = e.dense;
  return out;
}

Tensor anchor_paths(const Tensor& points, const Tensor& speed_mps) {
  const Tensor chord = points.norm(2, -1);                       // T x Q
  const Tensor control_x = 0.5 * chord;                          // P1 = (control_x, 0)
  const Tensor p1 = torch::stack({control_x, torch::zeros_like(control_x)}, -1);
  const Tensor length = (0.5 * (chord + control_x + (points - p1).norm(2, -1))).clamp_min(1e-3);
  const Tensor v0 = speed_mps.view({-1, 1}).expand_as(length).clamp_min(0.0);
  const double horizon = kFutureSteps * kStepLength_s;
  const Tensor accel = (2.0 * (length - v0 * horizon) / (horizon * horizon)).clamp(-5.0, 3.0);
  const Tensor t = (torch::arange(1, kFutureSteps + 1, points.options()) * kStepLength_s).view({1, 1, -1});
  // Decelerating profiles stop rather than reverse.
  const Tensor t_stop = torch::where(accel < 0, v0 / (-accel).clamp_min(1e-6), torch::full_like(v0, 1e9)).unsqueeze(-1);
  const Tensor tc = torch::minimum(t, t_stop);
  const Tensor s = v0.unsqueeze(-1) * tc + 0.5 * accel.unsqueeze(-1) * tc * tc;
  const Tensor u = (s / length.unsqueeze(-1)).clamp(0.0, 1.0).unsqueeze(-1);  // T x Q x 80 x 1
  return 2.0 * u * (1.0 - u) * p1.unsqueeze(2) + u * u * points.unsqueeze(2);
}

Tensor positive_queries(const Tensor& intention_points, const Tensor& future, const Tensor& valid) {
  const std::int64_t T = future.size(0);
  const Tensor steps = torch::arange(kFutureSteps, torch::kLong).view({1, -1}).expand({T, kFutureSteps});
  const Tensor last = torch::where(valid, steps, torch::zeros_like(steps)).amax(1);
  Tensor end = future.narrow(-1, 0, 2).gather(1, last.view({T, 1, 1}).expand({T, 1, 2})).squeeze(1);
  end = torch::where(valid.any(1, true), end, torch::zeros_like(end));
  return (intention_points - end.unsqueeze(1)).norm(2, -1).argmin(1);
}

Tensor gaussian_nll(const Tensor& traj, const Tensor& gt_xy) {
  const Tensor dx = gt_xy.select(-1, 0) - traj.select(-1, 0), dy = gt_xy.select(-1, 1) - traj.select(-1, 1);
  const Tensor ls1 = traj.select(-1, 2).clamp(kLogSigmaMin, kLogSigmaMax), ls2 = traj.select(-1, 3).clamp(kLogSigmaMin, kLogSigmaMax);
  const Tensor rho = traj.select(-1, 4).clamp(-kRhoMax, kRhoMax);
  const Tensor s1 = ls1.exp(), s2 = ls2.exp(), one_minus = 1.0 - rho * rho;
  return ls1 + ls2 + 0.5 * one_minus.log() +
         (dx * dx / (s1 * s1) + dy * dy / (s2 * s2) - 2.0 * rho * dx * dy / (s1 * s2)) / (2.0 * one_minus);
}

LossTerms loss(const Output& out, const Batch& b, const MtrTrainConfig& w, double target_share) {
  const std::int64_t T = b.target_future.size(0);
  const Tensor positive = positive_queries(b.intention_points, b.target_future, b.target_future_valid);
  const Tensor valid = b.target_future_valid.to(torch::kFloat);
  const Tensor rows = torch::arange(T, torch::kLong);
  if (out.positive.defined() && !torch::equal(out.positive, positive)) {
    throw std::invalid_argument("mtr::loss: the output was decoded for other positive queries than the batch's");
  }
  LossTerms terms;
  terms.reg = terms.vel = terms.cls = torch::zeros({});
  for (std::size_t l = 0; l < out.trajectories.size(); ++l) {
    const Tensor traj = out.positive.defined() ? out.trajectories[l].select(1, 0) : out.trajectories[l].index({rows, positive});  // T x 80 x 7
    terms.reg = terms.reg + (gaussian_nll(traj, b.target_future.narrow(-1, 0, 2)) * valid).sum(1).mean();
    terms.vel = terms.vel + ((traj.narrow(-1, 5, 2) - b.target_future.narrow(-1, 2, 2)).abs().sum(-1) * valid).sum(1).mean();
    terms.cls = terms.cls + torch::nn::functional::cross_entropy(out.scores[l], positive);
  }
  const double layers = static_cast<double>(out.trajectories.size());
  terms.reg = terms.reg / layers;
  terms.vel = terms.vel / layers;
  terms.cls = terms.cls / layers;
  if (target_share != 1.0) {
    terms.reg = target_share * terms.reg;
    terms.vel = target_share * terms.vel;
    terms.cls = target_share * terms.cls;
  }
  terms.dense = out.dense.defined() ? dense_loss(out.dense, b) : torch::zeros({});
  terms.total = w.weight_reg * terms.reg + w.weight_vel * terms.vel + w.weight_cls * terms.cls + w.weight_dense * terms.dense;
  return terms;
}

Tensor dense_loss(const Tensor& dense, const Batch& b) { return dense_loss(dense, b, {0, dense.size(0)}); }

Tensor dense_loss(const Tensor& dense, const Batch& b, Rows agents) {
  const Tensor valid = rows_of(b.agent_future_valid, agents);
  const Tensor dense_err = ((dense - rows_of(b.agent_future, agents)).abs().sum(-1) * valid.to(torch::kFloat)).sum(1);
  return dense_err.sum() / b.agent_future_valid.any(1).sum().clamp_min(1).to(torch::kFloat);
}

Batch target_slice(const Batch& b, std::int64_t begin, std::int64_t count) {
  Batch out = b;
  for (Tensor* t : {&out.target_token, &out.target_context_agents, &out.target_context_polylines, &out.target_speed,
                    &out.intention_points, &out.target_future, &out.target_future_valid}) {
    if (t->defined()) *t = t->narrow(0, begin, count);
  }
  return out;
}

torch::Tensor intention_point_tensor(const SceneInputs& in) {
  return torch::from_blob(const_cast<float*>(in.intention_points.data()), {in.targets, in.queries, 2}, torch::kFloat).clone();
}

Batch to_batch(const SceneInputs& in) {
  auto f32 = [](const std::vector<float>& v, std::vector<std::int64_t> shape) {
    return torch::from_blob(const_cast<float*>(v.data()), shape, torch::kFloat).clone();
  };
  auto i64 = [](const std::vector<std::int64_t>& v, std::vector<std::int64_t> shape) {
    return torch::from_blob(const_cast<std::int64_t*>(v.data()), shape, torch::kLong).clone();
  };
  auto mask = [](const std::vector<std::uint8_t>& v, std::vector<std::int64_t> shape) {
    return torch::from_blob(const_cast<std::uint8_t*>(v.data()), shape, torch::kUInt8).to(torch::kBool);
  };
  const std::int64_t A = in.agents, P = in.polylines, T = in.targets, H = in.history, L = in.points_per_polyline;
  Batch b;
  b.agents = A;
  b.polylines = P;
  b.agent_points = f32(in.agent_points, {A, H, kAgentFeatures});
  b.agent_valid = mask(in.agent_valid, {A, H});
  b.map_points = f32(in.map_points, {P, L, kMapFeatures});
  b.map_valid = mask(in.map_valid, {P, L});
  b.token_pose = f32(in.token_pose, {A + P, 3});
  b.token_neighbours = i64(in.token_neighbours, {A + P, in.neighbours});
  b.target_token = i64(in.target_token, {T});
  b.target_context_agents = i64(in.target_context_agents, {T, in.target_agents});
  b.target_context_polylines = i64(in.target_context_polylines, {T, in.target_polylines});
  b.target_speed = f32(in.target_speed_mps, {T});
  b.intention_points = intention_point_tensor(in);
  if (!in.target_future.empty()) {
    b.target_future = f32(in.target_future, {T, kFutureSteps, kFutureFeatures});
    b.target_future_valid = mask(in.target_future_valid, {T, kFutureSteps});
    b.agent_future = f32(in.agent_future, {A, kFutureSteps, kFutureFeatures});
    b.agent_future_valid = mask(in.agent_future_valid, {A, kFutureSteps});
  }
  return b;
}

}  // namespace intentloop::mtr
