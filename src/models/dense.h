// Owns the models' dense matrix products and the GRU recurrence, forward and backward, on
// oneDNN, and the few fused elementwise passes beside them (GRU gates, the MS-GCN's
// normalise-and-activate). libtorch 1.13 sends fp32 products to OpenBLAS, whose AVX2 kernels (OPENBLAS_CORETYPE
// pins those, and posegen leaves it alone) run at about half the rate of oneDNN's AVX-512
// sgemm here, and its CPU GRU is a chain of a dozen small autograd ops per frame. Here a Linear,
// a GCN mixing product and a GRU cell or whole GRU layer are each one autograd node whose
// backward is written out and runs on the same GEMMs; on AVX-512 CPUs the GRU's elementwise
// part is one fused pass per batch row as well (see fused_gates_available()).
//
// Precision: fp32, or bf16 operands with fp32 accumulation and fp32 outputs (oneDNN's
// gemm_bf16bf16f32, AVX-512 BF16 units). Only the GEMM operands are rounded to bf16: weights,
// gradients, optimiser state and every elementwise op (gates, FK, losses) stay fp32.
// Off the CPU or for other dtypes, libtorch's own ops run.
#pragma once
#include <string>
#include <vector>

#include <torch/torch.h>

namespace posegen {

enum class GemmPrecision { fp32, bf16 };
// "fp32" | "bf16" | "auto"; anything else fails naming `source`. bf16 also fails, with the reason,
// where this CPU has no bf16 GEMM. "auto" is bf16 where the CPU has AVX-512 BF16 instructions (the
// faster route, with quality equal to fp32's at 50,000 iterations) and fp32 elsewhere.
GemmPrecision gemm_precision_from_name(const std::string& name, const std::string& source);
std::string gemm_precision_name(GemmPrecision precision);
// This thread's precision for the products below (fp32 unless a scope says otherwise).
GemmPrecision gemm_precision();
struct GemmPrecisionScope {
  explicit GemmPrecisionScope(GemmPrecision precision);
  ~GemmPrecisionScope();
  GemmPrecisionScope(const GemmPrecisionScope&) = delete;
  GemmPrecisionScope& operator=(const GemmPrecisionScope&) = delete;
  GemmPrecision previous;
};

// input (..., K) x weight (N, K)^T + bias (N,) -> (..., N), as torch::linear.
torch::Tensor dense_linear(const torch::Tensor& input, const torch::Tensor& weight, const torch::Tensor& bias);
// bias (N,) + input (M, K) x matrix (K, N) -> (M, N), as torch::addmm with a broadcast bias.
torch::Tensor dense_addmm(const torch::Tensor& bias, const torch::Tensor& input, const torch::Tensor& matrix);

// PyTorch's GRU (gates r, z, n) from precomputed input gates x W_ih^T + b_ih, which do not
// depend on the recurrence and so can be one product over all frames:
//   one step:  input_gates (B, 3H), hidden (B, H) -> (B, H)
//   a layer:   input_gates (T, B, 3H), initial hidden (B, H) -> hidden states (T, B, H)
torch::Tensor gru_cell_from_gates(const torch::Tensor& input_gates, const torch::Tensor& hidden,
                                  const torch::Tensor& weight_hh, const torch::Tensor& bias_hh);
torch::Tensor gru_layer_from_gates(const torch::Tensor& input_gates, const torch::Tensor& initial_hidden,
                                   const torch::Tensor& weight_hh, const torch::Tensor& bias_hh);
// The GRU's elementwise part (gates, candidate, new state and their backward) runs as one pass
// per batch row on CPUs with AVX-512, with glibc's vectorised exp and tanh; elsewhere as
// libtorch's elementwise ops.
bool fused_gates_available();
// Inside a FusedPassesScope(false) this file's fused passes step aside for the plain libtorch
// route they replace: the GRU gates and the normalise-and-activate run as libtorch's ops, and a
// SharedWeightGradients scope shares nothing. Tests and benchmarks compare the two.
struct FusedPassesScope {
  explicit FusedPassesScope(bool enabled);
  ~FusedPassesScope();
  FusedPassesScope(const FusedPassesScope&) = delete;
  FusedPassesScope& operator=(const FusedPassesScope&) = delete;
  bool previous;
};
// A frame-by-frame loop (the fed-back pass) puts the same weights into a product every frame,
// and autograd would add up each weight's gradient one frame at a time: an add of the whole
// weight per frame and use, about a tenth of the `proposed` step (its 384 x 384 GCN mixing
// matrices). Within this scope (one per thread, nestable) the dense products and GRU cells that
// take a weight wanting gradients accumulate that gradient into one buffer per weight, by their
// GEMM's beta = 1, and autograd receives each buffer once, after the last frame's backward.
// A graph built inside the scope can be backpropagated once (no retain_graph). In bf16 the scope
// also rounds each such weight to bf16 once, and all its products take and save that one copy
// instead of a copy each frame: the same values, a tenth less peak memory in a `proposed` step.
struct SharedWeightGradients {
  SharedWeightGradients();
  ~SharedWeightGradients();
  SharedWeightGradients(const SharedWeightGradients&) = delete;
  SharedWeightGradients& operator=(const SharedWeightGradients&) = delete;
  struct Entry {
    torch::Tensor weight;    // as the caller passed it
    torch::Tensor alias;     // what the products take: its autograd node hands on `gradient`
    torch::Tensor gradient;  // the products' summed weight gradient
    torch::Tensor bf16_operand;  // the weight in bf16, made by the first bf16 product (undefined before)
  };
  std::vector<Entry> entries;
  SharedWeightGradients* previous;
};

// leaky_relu(layer_norm(x over its last dimension, weight, bias, eps), negative_slope), (..., C),
// as one pass over each row forward and one backward; the MS-GCN's normalise-and-activate. Its
// rows are short (C = 16), where libtorch's layer_norm, its backward and leaky_relu's two passes
// cost a tenth of the `proposed` step. libtorch's ops off the dense route.
torch::Tensor layer_norm_leaky_relu(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                    double eps, double negative_slope);

// The Lie head's elementwise tail, on (N, C) rows, as one node each instead of a narrow, tanh,
// mul and cat (and their backward nodes) a frame: tanh(x[:, first:]), contiguous; and
// [x[:, :first], scale * tanh(rotations)]. tanh is libmvec's where the fused passes run (equal to
// libtorch's within float rounding); libtorch's ops off the dense route or in FusedPassesScope(false).
torch::Tensor tanh_columns(const torch::Tensor& x, int64_t first);
torch::Tensor keep_then_scaled_tanh(const torch::Tensor& x, int64_t first, const torch::Tensor& rotations,
                                    double scale);

// Whether the oneDNN routes above serve these tensors (CPU float32); otherwise callers use libtorch's ops.
bool dense_route(std::initializer_list<const torch::Tensor*> tensors);

// tensor.to(kBFloat16), contiguous: the same bits (round to nearest, ties to even) for a CPU float32
// tensor, by one pass without libtorch's dispatch, which costs more than the rounding of a (B, H)
// GEMM operand; a step rounds over a thousand. Other tensors go through libtorch.
torch::Tensor bf16_rounded(const torch::Tensor& tensor);

// torch::nn::Linear whose forward is dense_linear; same parameters, names and initialisation,
// so checkpoints of either load into the other.
struct LinearImpl : torch::nn::LinearImpl {
  using torch::nn::LinearImpl::LinearImpl;
  torch::Tensor forward(const torch::Tensor& input) { return dense_linear(input, weight, bias); }
};
TORCH_MODULE(Linear);

}  // namespace posegen
