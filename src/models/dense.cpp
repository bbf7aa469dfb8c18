#include "models/dense.h"

#include <dnnl.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>

#include "util/error.h"
#include "util/simd.h"

// oneDNN 2.6 exports its bf16 GEMM (row-major, bf16 A and B, fp32 C) but its public header does
// not declare it; its bfloat16_t is a 16-bit value type, passed here as its bit pattern.
extern "C" dnnl_status_t dnnl_gemm_bf16bf16f32(char transa, char transb, dnnl_dim_t M, dnnl_dim_t N, dnnl_dim_t K,
                                               float alpha, const uint16_t* A, dnnl_dim_t lda, const uint16_t* B,
                                               dnnl_dim_t ldb, float beta, float* C, dnnl_dim_t ldc);

#if defined(POSEGEN_MVEC_AVX512)
#define POSEGEN_FUSED_GATES 1
#endif

namespace posegen {
namespace {

using torch::Tensor;
using torch::autograd::AutogradContext;
using torch::autograd::variable_list;

thread_local GemmPrecision current_precision = GemmPrecision::fp32;
thread_local bool fused_passes_wanted = true;
thread_local SharedWeightGradients* shared_weight_scope = nullptr;

// c (M, N) = op(a) op(b) + beta c, row-major; a and b contiguous, both float or both bf16;
// c float with unit column stride (it may be a slice of a larger buffer).
void gemm(const Tensor& a, bool transpose_a, const Tensor& b, bool transpose_b, float beta, Tensor& c) {
  const int64_t m = c.size(0), n = c.size(1), k = transpose_a ? a.size(0) : a.size(1);
  if (m == 0 || n == 0) return;
  if (k == 0) {
    beta == 0.0f ? c.zero_() : c.mul_(beta);  // beta = 0: c may be uninitialised
    return;
  }
  const char ta = transpose_a ? 'T' : 'N', tb = transpose_b ? 'T' : 'N';
  dnnl_status_t status;
  if (a.scalar_type() == torch::kBFloat16) {
    status = dnnl_gemm_bf16bf16f32(ta, tb, m, n, k, 1.0f, reinterpret_cast<const uint16_t*>(a.data_ptr()), a.size(1),
                                   reinterpret_cast<const uint16_t*>(b.data_ptr()), b.size(1), beta,
                                   c.data_ptr<float>(), c.stride(0));
  } else {
    status = dnnl_sgemm(ta, tb, m, n, k, 1.0f, a.data_ptr<float>(), a.size(1), b.data_ptr<float>(), b.size(1), beta,
                        c.data_ptr<float>(), c.stride(0));
  }
  if (status != dnnl_success) fail("oneDNN GEMM", "failed with status " + std::to_string(static_cast<int>(status)));
}

// A float rounded to bf16 as c10::BFloat16 rounds it (to nearest, ties to even; NaN to a quiet NaN).
uint16_t bf16_bits(float value) {
  if (std::isnan(value)) return 0x7FC0;
  uint32_t bits;
  std::memcpy(&bits, &value, sizeof bits);
  return static_cast<uint16_t>((bits + 0x7FFFu + ((bits >> 16) & 1u)) >> 16);
}

#ifdef POSEGEN_X86_INTRINSICS
__attribute__((target("avx512f"))) void round_to_bf16_avx512(const float* in, uint16_t* out, int64_t count) {
  const __m512i bias = _mm512_set1_epi32(0x7FFF), one = _mm512_set1_epi32(1), quiet_nan = _mm512_set1_epi32(0x7FC0);
  int64_t i = 0;
  for (; i + 16 <= count; i += 16) {
    const __m512 values = _mm512_loadu_ps(in + i);
    const __m512i bits = _mm512_castps_si512(values);
    const __m512i lowest_kept = _mm512_and_si512(_mm512_srli_epi32(bits, 16), one);
    __m512i rounded = _mm512_srli_epi32(_mm512_add_epi32(bits, _mm512_add_epi32(bias, lowest_kept)), 16);
    rounded = _mm512_mask_blend_epi32(_mm512_cmp_ps_mask(values, values, _CMP_ORD_Q), quiet_nan, rounded);
    _mm256_storeu_si256(reinterpret_cast<__m256i*>(out + i), _mm512_cvtepi32_epi16(rounded));
  }
  for (; i < count; ++i) out[i] = bf16_bits(in[i]);
}
#endif

void round_to_bf16(const float* in, uint16_t* out, int64_t count) {
#ifdef POSEGEN_X86_INTRINSICS
  if (cpu_has_avx512()) return round_to_bf16_avx512(in, out, count);
#endif
  for (int64_t i = 0; i < count; ++i) out[i] = bf16_bits(in[i]);
}

// A GEMM operand in the given precision, contiguous.
Tensor operand(const Tensor& tensor, GemmPrecision precision) {
  return precision == GemmPrecision::bf16 ? bf16_rounded(tensor) : tensor.contiguous();
}

GemmPrecision precision_of(const Tensor& operand_tensor) {
  return operand_tensor.scalar_type() == torch::kBFloat16 ? GemmPrecision::bf16 : GemmPrecision::fp32;
}

// A fresh (rows, columns) output holding the bias in every row. Always a new buffer: for one row,
// bias.expand(...).contiguous() would be the bias itself, and the GEMM would accumulate into it.
// Filled by a memcpy a row rather than copy_ of the expanded bias, whose dispatch costs more than
// the copy at a frame's size, several times a frame in the fed-back loop.
Tensor bias_rows(const Tensor& bias, int64_t rows, int64_t columns, const torch::TensorOptions& options) {
  if (!bias.defined() || bias.numel() == 0) return torch::zeros({rows, columns}, options);
  auto out = torch::empty({rows, columns}, options);
  if (!dense_route({&bias}) || !bias.is_contiguous() || bias.numel() != columns)
    return out.copy_(bias.expand({rows, columns}));
  const float* source = bias.data_ptr<float>();
  float* target = out.data_ptr<float>();
  for (int64_t row = 0; row < rows; ++row) std::memcpy(target + row * columns, source, columns * sizeof(float));
  return out;
}

// libtorch's custom functions take no undefined tensor inputs, so "no bias" travels as an empty one.
Tensor bias_or_empty(const Tensor& bias, const Tensor& like) {
  return bias.defined() ? bias : torch::empty({0}, like.options());
}

// The node between a weight and its products inside a SharedWeightGradients scope. It runs after
// every product that took its output has run its backward (they are its only consumers), so by
// then `gradient` holds their sum; the products hand autograd no weight gradient of their own.
struct ShareWeight : torch::autograd::Function<ShareWeight> {
  static Tensor forward(AutogradContext* ctx, const Tensor& weight, const Tensor& gradient) {
    ctx->saved_data["gradient"] = gradient;
    ctx->set_materialize_grads(false);  // the products send none: no zero-filled weight to add
    return weight.clone();              // a tensor of its own, so autograd routes it through this node
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    if (ctx->saved_data.count("used"))
      fail("shared weight gradients", "a graph built inside the scope was backpropagated twice");
    ctx->saved_data["used"] = true;
    auto gradient = ctx->saved_data["gradient"].toTensor();
    // A consumer off the dense route (none today) would send its gradient the usual way.
    return {grads[0].defined() ? gradient + grads[0] : gradient, Tensor()};
  }
};

// The weight a product should take, the buffer its weight gradient accumulates in (empty: none,
// the gradient goes to autograd as usual), and its GEMM operand where the scope keeps one for
// this precision (empty: the product makes its own from `weight`).
struct ProductWeight {
  Tensor weight, gradient, operand;
};
ProductWeight product_weight(const Tensor& weight) {
  const auto none = torch::empty({0}, weight.options().requires_grad(false));
  if (!shared_weight_scope || !fused_passes_wanted || !weight.requires_grad() || !torch::GradMode::is_enabled() ||
      !dense_route({&weight}))
    return {weight, none, none};
  SharedWeightGradients::Entry* entry = nullptr;
  for (auto& candidate : shared_weight_scope->entries)
    if (candidate.weight.unsafeGetTensorImpl() == weight.unsafeGetTensorImpl()) {
      entry = &candidate;
      break;
    }
  if (!entry) {
    auto gradient = torch::zeros(weight.sizes(), weight.options().requires_grad(false));
    auto alias = ShareWeight::apply(weight, gradient);
    shared_weight_scope->entries.push_back({weight, alias, gradient, Tensor()});
    entry = &shared_weight_scope->entries.back();
  }
  if (gemm_precision() != GemmPrecision::bf16) return {entry->alias, entry->gradient, none};
  // detach(): the rounded copy is an operand, not a node of the graph (the products' backward
  // sends the weight's gradient).
  if (!entry->bf16_operand.defined()) entry->bf16_operand = operand(weight.detach(), GemmPrecision::bf16);
  return {entry->alias, entry->gradient, entry->bf16_operand};
}

// A product's weight operand: the scope's where it keeps one, else made here.
Tensor weight_operand(const Tensor& weight, const Tensor& kept, GemmPrecision precision) {
  return kept.numel() > 0 ? kept : operand(weight, precision);
}

// A product's weight gradient: into the shared buffer where there is one (then none goes to
// autograd), else a fresh tensor of `shape`. `compute(out, beta)` writes it by one GEMM.
template <typename Gemm>
Tensor weight_gradient(Tensor shared, c10::IntArrayRef shape, const torch::TensorOptions& options,
                       const Gemm& compute) {
  if (shared.numel() > 0) {
    compute(shared, 1.0f);
    return Tensor();
  }
  auto gradient = torch::empty(shape, options);
  compute(gradient, 0.0f);
  return gradient;
}

// y (M, N) = x (M, K) op(w) + bias, op(w) = w^T for a Linear weight (N, K), w for a matrix (K, N).
// `shared_gradient` and `kept_operand`: product_weight's buffer and operand, or empty.
struct DenseProduct : torch::autograd::Function<DenseProduct> {
  static Tensor forward(AutogradContext* ctx, const Tensor& x, const Tensor& w, const Tensor& bias, bool linear_weight,
                        const Tensor& shared_gradient, const Tensor& kept_operand) {
    const GemmPrecision precision = gemm_precision();
    auto x_operand = operand(x, precision), w_operand = weight_operand(w, kept_operand, precision);
    auto y = bias_rows(bias, x.size(0), linear_weight ? w.size(0) : w.size(1), x.options());
    gemm(x_operand, false, w_operand, linear_weight, 1.0f, y);
    ctx->saved_data["x"] = x_operand;
    ctx->saved_data["w"] = w_operand;
    ctx->saved_data["linear_weight"] = linear_weight;
    ctx->saved_data["has_bias"] = bias.numel() > 0;
    ctx->saved_data["shared_gradient"] = shared_gradient;
    return y;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto x = ctx->saved_data["x"].toTensor(), w = ctx->saved_data["w"].toTensor();
    const bool linear_weight = ctx->saved_data["linear_weight"].toBool();
    const auto& dy = grads[0];                                // (M, N)
    const auto dy_operand = operand(dy, precision_of(x));
    Tensor dx, dw, dbias;
    if (ctx->needs_input_grad(0)) {
      dx = torch::empty({x.size(0), x.size(1)}, dy.options());
      gemm(dy_operand, false, w, !linear_weight, 0.0f, dx);  // dy w, or dy w^T
    }
    if (ctx->needs_input_grad(1)) {
      dw = weight_gradient(ctx->saved_data["shared_gradient"].toTensor(), w.sizes(), dy.options(),
                           [&](Tensor& out, float beta) {
                             if (linear_weight) {
                               gemm(dy_operand, true, x, false, beta, out);  // dy^T x: (N, K)
                             } else {
                               gemm(x, true, dy_operand, false, beta, out);  // x^T dy: (K, N)
                             }
                           });
    }
    if (ctx->saved_data["has_bias"].toBool() && ctx->needs_input_grad(2)) dbias = dy.sum(0);
    return {dx, dw, dbias, Tensor(), Tensor(), Tensor()};
  }
};

// The GRU's elementwise part, with r, z, n = sigmoid, sigmoid, tanh of
//   gi_r + gh_r, gi_z + gh_z, gi_n + r * gh_n, and h' = (1 - z) n + z h,
// written into caller-owned buffers so a whole layer reuses one allocation per quantity.
struct GateBuffers {
  Tensor reset_update;  // (B, 2H): r and z
  Tensor candidate;     // (B, H): n
  Tensor hidden_gates;  // (B, 3H): h W_hh^T + b_hh
};

// What the gates' backward writes, into caller-owned buffers.
struct GateGradients {
  Tensor d_input_gates;   // (B, 3H) float
  // (B, 3H) d gh, in the precision of the GEMMs that take it (float32, or bf16: rounded as the
  // pass writes it, so neither the whole float rows nor a separate rounding pass is needed).
  Tensor d_hidden_gates;
  // (ceil(B / kBiasRowBlock), 3H) float: row block k's d gh summed into row k, added to; the
  // bias gradient is their sum. Undefined where no bias gradient is wanted.
  Tensor d_bias_blocks;
  Tensor d_hidden;        // (B, H) float: d h' * z, the direct part of d h
};

// The bias gradient sums its rows in blocks of this many, whatever the thread count: the blocks
// are the unit the threads split (so no two threads add into one block) and summing them in
// order afterwards gives the same result at any thread count.
constexpr int64_t kBiasRowBlock = 32;

Tensor bias_blocks(int64_t batch, int64_t columns, const torch::TensorOptions& options) {
  return torch::zeros({(batch + kBiasRowBlock - 1) / kBiasRowBlock, columns}, options);
}

// The widest hidden state the fused backward takes (it keeps a row's d gh on the stack).
constexpr int64_t kMaxFusedHidden = 1024;

#ifdef POSEGEN_FUSED_GATES
// The same arithmetic as the libtorch ops below, one pass per batch row instead of a dozen
// (B, H)-sized ops per frame: a row's gates (3H floats) stay in L1 between the steps. Every
// pointer is a contiguous (B, .) block, of which rows [row_begin, row_end) are done. Compiled for
// AVX-512 and called only where the CPU has it.
enum class Transcendental { exp, tanh };

__attribute__((target("avx512f"))) inline __m512 transcendental16(__m512 lanes, Transcendental function) {
  return function == Transcendental::exp ? _ZGVeN16v_expf(lanes) : _ZGVeN16v_tanhf(lanes);
}

__attribute__((target("avx512f"))) void apply_in_place(float* values, int64_t count, Transcendental function) {
  int64_t i = 0;
  for (; i + 16 <= count; i += 16) _mm512_storeu_ps(values + i, transcendental16(_mm512_loadu_ps(values + i), function));
  if (i < count) {
    const __mmask16 tail = static_cast<__mmask16>((1u << (count - i)) - 1);
    _mm512_mask_storeu_ps(values + i, tail, transcendental16(_mm512_maskz_loadu_ps(tail, values + i), function));
  }
}

// Where bias is not null, hidden_gates holds h W_hh^T alone: the pass adds b_hh to each gate as it
// reads it, and stores the n third with it (the backward reads gh_n + b_n).
__attribute__((target("avx512f"))) void fused_gates_forward(int64_t row_begin, int64_t row_end, int64_t h,
                                                            const float* __restrict input_gates,
                                                            float* __restrict hidden_gates,
                                                            const float* __restrict bias,
                                                            const float* __restrict hidden,
                                                            float* __restrict reset_update,
                                                            float* __restrict candidate,
                                                            float* __restrict next_hidden) {
  for (int64_t b = row_begin; b < row_end; ++b) {
    const float *gi = input_gates + b * 3 * h, *previous = hidden + b * h;
    float *gh = hidden_gates + b * 3 * h, *rz = reset_update + b * 2 * h, *n = candidate + b * h,
          *next = next_hidden + b * h;
    if (bias) {
      for (int64_t j = 0; j < 2 * h; ++j) rz[j] = -(gi[j] + (gh[j] + bias[j]));
      for (int64_t j = 2 * h; j < 3 * h; ++j) gh[j] += bias[j];
    } else {
      for (int64_t j = 0; j < 2 * h; ++j) rz[j] = -(gi[j] + gh[j]);
    }
    apply_in_place(rz, 2 * h, Transcendental::exp);
    for (int64_t j = 0; j < 2 * h; ++j) rz[j] = 1.0f / (1.0f + rz[j]);  // sigmoid
    for (int64_t j = 0; j < h; ++j) n[j] = gi[2 * h + j] + rz[j] * gh[2 * h + j];
    apply_in_place(n, h, Transcendental::tanh);
    for (int64_t j = 0; j < h; ++j) next[j] = (previous[j] - n[j]) * rz[h + j] + n[j];
  }
}

// The backward's saved activations were written a whole forward pass earlier and come from
// memory: asking for a row this many rows ahead keeps more of them in flight than the hardware
// prefetcher does over six streams.
constexpr int64_t kPrefetchRows = 2;

__attribute__((target("avx512f"))) inline void prefetch_row(const float* row, int64_t count) {
  for (int64_t i = 0; i < count; i += 16) _mm_prefetch(reinterpret_cast<const char*>(row + i), _MM_HINT_T0);
}

// d h' is d_next, plus d_carry where that is not null (the gradient through the later frames).
// d gh goes to d_hidden_gates (float rows) or, where that is null, rounded to d_hidden_gates_bf16;
// where d_bias_blocks is not null, row b's d gh is also added into its row b / kBiasRowBlock.
__attribute__((target("avx512f"))) void fused_gates_backward(int64_t row_begin, int64_t row_end, int64_t h,
                                                             const float* __restrict d_next,
                                                             const float* __restrict d_carry,
                                                             const float* __restrict reset_update,
                                                             const float* __restrict candidate,
                                                             const float* __restrict hidden_gates,
                                                             const float* __restrict hidden,
                                                             float* __restrict d_input_gates,
                                                             float* __restrict d_hidden_gates,
                                                             uint16_t* __restrict d_hidden_gates_bf16,
                                                             float* __restrict d_bias_blocks,
                                                             float* __restrict d_hidden) {
  float row_buffer[3 * kMaxFusedHidden];  // a bf16 row's d gh before rounding, in L1
  for (int64_t b = row_begin; b < row_end; ++b) {
    if (b + kPrefetchRows < row_end) {
      const int64_t ahead = b + kPrefetchRows;
      prefetch_row(reset_update + ahead * 2 * h, 2 * h);
      prefetch_row(candidate + ahead * h, h);
      prefetch_row(hidden_gates + ahead * 3 * h + 2 * h, h);
      prefetch_row(hidden + ahead * h, h);
      prefetch_row(d_next + ahead * h, h);
      if (d_carry) prefetch_row(d_carry + ahead * h, h);
    }
    const float *upstream = d_next + b * h, *carry = d_carry ? d_carry + b * h : nullptr;
    const float *rz = reset_update + b * 2 * h, *n = candidate + b * h, *gh_n = hidden_gates + b * 3 * h + 2 * h;
    const float* previous = hidden + b * h;
    float *d_gi = d_input_gates + b * 3 * h, *d_h = d_hidden + b * h;
    float* __restrict d_gh = d_hidden_gates ? d_hidden_gates + b * 3 * h : row_buffer;
    for (int64_t j = 0; j < h; ++j) {
      const float dh = carry ? upstream[j] + carry[j] : upstream[j];
      const float r = rz[j], z = rz[h + j];
      d_h[j] = dh * z;
      const float d_candidate = dh - dh * z;                   // d n = d h' (1 - z)
      const float d_n = d_candidate - d_candidate * n[j] * n[j];  // d n (1 - n^2)
      const float d_r = d_n * gh_n[j] * (r - r * r), d_z = (previous[j] - n[j]) * dh * (z - z * z);
      d_gi[j] = d_gh[j] = d_r;
      d_gi[h + j] = d_gh[h + j] = d_z;
      d_gi[2 * h + j] = d_n;
      d_gh[2 * h + j] = d_n * r;
    }
    if (d_bias_blocks) {
      float* sums = d_bias_blocks + (b / kBiasRowBlock) * 3 * h;
      for (int64_t j = 0; j < 3 * h; ++j) sums[j] += d_gh[j];
    }
    if (!d_hidden_gates) round_to_bf16_avx512(d_gh, d_hidden_gates_bf16 + b * 3 * h, 3 * h);
  }
}

// The dense route's tensors (CPU float32; undefined ones pass), each contiguous.
bool fused_gates_serve(std::initializer_list<const Tensor*> tensors) {
  if (!fused_gates_available() || !fused_passes_wanted || !dense_route(tensors)) return false;
  for (const Tensor* tensor : tensors)
    if (tensor->defined() && !tensor->is_contiguous()) return false;
  return true;
}

// A frame's rows are independent: split them between libtorch's threads (the second of two
// would otherwise wait through the gates of every frame), in whole blocks of kBiasRowBlock rows.
template <typename Body>
void for_rows(int64_t batch, const Body& body) {
  at::parallel_for(0, (batch + kBiasRowBlock - 1) / kBiasRowBlock, /*grain_size=*/1, [&](int64_t first, int64_t last) {
    body(first * kBiasRowBlock, std::min(batch, last * kBiasRowBlock));
  });
}
#endif

// Whether gates_forward runs the fused pass for these tensors, so that a GRU's product can leave
// b_hh out of its GEMM (beta = 0, no pass filling every row with the bias first) and hand it to the pass.
bool gates_take_bias(const Tensor& input_gates, const Tensor& hidden, const Tensor& bias) {
#ifdef POSEGEN_FUSED_GATES
  return bias.numel() > 0 && fused_gates_serve({&input_gates, &hidden, &bias});
#else
  (void)input_gates, (void)hidden, (void)bias;
  return false;
#endif
}

// `bias`: undefined where gates.hidden_gates includes b_hh already; else b_hh (3H), added here.
void gates_forward(const Tensor& input_gates, GateBuffers& gates, const Tensor& hidden, Tensor& next_hidden,
                   const Tensor& bias) {
  const int64_t h = hidden.size(1);
#ifdef POSEGEN_FUSED_GATES
  if (fused_gates_serve({&input_gates, &gates.reset_update, &gates.candidate, &gates.hidden_gates, &hidden,
                         &next_hidden, &bias})) {
    const float* bias_values = bias.defined() ? bias.data_ptr<float>() : nullptr;
    for_rows(hidden.size(0), [&](int64_t begin, int64_t end) {
      fused_gates_forward(begin, end, h, input_gates.data_ptr<float>(), gates.hidden_gates.data_ptr<float>(),
                          bias_values, hidden.data_ptr<float>(), gates.reset_update.data_ptr<float>(),
                          gates.candidate.data_ptr<float>(), next_hidden.data_ptr<float>());
    });
    return;
  }
#endif
  if (bias.defined()) gates.hidden_gates.add_(bias);
  at::add_out(gates.reset_update, input_gates.narrow(1, 0, 2 * h), gates.hidden_gates.narrow(1, 0, 2 * h));
  gates.reset_update.sigmoid_();
  const auto reset = gates.reset_update.narrow(1, 0, h), update = gates.reset_update.narrow(1, h, h);
  at::addcmul_out(gates.candidate, input_gates.narrow(1, 2 * h, h), reset, gates.hidden_gates.narrow(1, 2 * h, h));
  gates.candidate.tanh_();
  at::sub_out(next_hidden, hidden, gates.candidate);
  next_hidden.mul_(update).add_(gates.candidate);
}

const Tensor kNoTensor;

// From d h' = d_next (+ d_carry, where defined), (B, H): writes `out` (see GateGradients).
void gates_backward(const Tensor& d_next, const Tensor& d_carry, const GateBuffers& gates, const Tensor& hidden,
                    GateGradients& out) {
  const int64_t h = hidden.size(1);
  const bool bf16_out = out.d_hidden_gates.scalar_type() == torch::kBFloat16;
#ifdef POSEGEN_FUSED_GATES
  if (h <= kMaxFusedHidden && out.d_hidden_gates.is_contiguous() &&
      fused_gates_serve({&d_next, &d_carry, &gates.reset_update, &gates.candidate, &gates.hidden_gates, &hidden,
                         &out.d_input_gates, bf16_out ? &kNoTensor : &out.d_hidden_gates, &out.d_bias_blocks,
                         &out.d_hidden})) {
    const float* carry = d_carry.defined() ? d_carry.data_ptr<float>() : nullptr;
    float* d_bias_blocks = out.d_bias_blocks.defined() ? out.d_bias_blocks.data_ptr<float>() : nullptr;
    float* d_gh = bf16_out ? nullptr : out.d_hidden_gates.data_ptr<float>();
    auto* d_gh_bf16 = bf16_out ? reinterpret_cast<uint16_t*>(out.d_hidden_gates.data_ptr()) : nullptr;
    for_rows(hidden.size(0), [&](int64_t begin, int64_t end) {
      fused_gates_backward(begin, end, h, d_next.data_ptr<float>(), carry, gates.reset_update.data_ptr<float>(),
                           gates.candidate.data_ptr<float>(), gates.hidden_gates.data_ptr<float>(),
                           hidden.data_ptr<float>(), out.d_input_gates.data_ptr<float>(), d_gh, d_gh_bf16,
                           d_bias_blocks, out.d_hidden.data_ptr<float>());
    });
    return;
  }
#endif
  const Tensor upstream = d_carry.defined() ? d_next + d_carry : d_next;
  const auto& rz = gates.reset_update;
  const auto reset = rz.narrow(1, 0, h), update = rz.narrow(1, h, h);
  const auto& n = gates.candidate;
  auto& d_input_gates = out.d_input_gates;
  auto d_hidden_gates = bf16_out ? torch::empty(out.d_hidden_gates.sizes(), d_input_gates.options()) : out.d_hidden_gates;
  at::mul_out(out.d_hidden, upstream, update);
  auto d_candidate = upstream - out.d_hidden;                       // d n = d h' (1 - z)
  auto d_n = d_input_gates.narrow(1, 2 * h, h);
  at::sub_out(d_n, d_candidate, d_candidate * n * n);               // d n (1 - n^2)
  auto d_gh_n = d_hidden_gates.narrow(1, 2 * h, h);
  at::mul_out(d_gh_n, d_n, reset);
  auto sigmoid_slope = rz - rz * rz;                                // r (1 - r), z (1 - z)
  auto d_r = d_input_gates.narrow(1, 0, h), d_z = d_input_gates.narrow(1, h, h);
  at::mul_out(d_r, d_n, gates.hidden_gates.narrow(1, 2 * h, h));
  d_r.mul_(sigmoid_slope.narrow(1, 0, h));
  at::sub_out(d_z, hidden, n);
  d_z.mul_(upstream).mul_(sigmoid_slope.narrow(1, h, h));
  d_hidden_gates.narrow(1, 0, 2 * h).copy_(d_input_gates.narrow(1, 0, 2 * h));
  if (out.d_bias_blocks.defined())
    for (int64_t block = 0; block < out.d_bias_blocks.size(0); ++block) {
      const int64_t first = block * kBiasRowBlock;
      out.d_bias_blocks[block] += d_hidden_gates.narrow(0, first, std::min(kBiasRowBlock, hidden.size(0) - first)).sum(0);
    }
  if (bf16_out) out.d_hidden_gates.copy_(bf16_rounded(d_hidden_gates));
}

struct GRUCellFunction : torch::autograd::Function<GRUCellFunction> {
  // input_gates (B, 3H), hidden (B, H) -> (B, H)
  static Tensor forward(AutogradContext* ctx, const Tensor& input_gates, const Tensor& hidden, const Tensor& weight_hh,
                        const Tensor& bias_hh, const Tensor& shared_gradient, const Tensor& kept_operand) {
    const GemmPrecision precision = gemm_precision();
    const int64_t batch = hidden.size(0), h = hidden.size(1);
    const auto options = hidden.options();
    auto w = weight_operand(weight_hh, kept_operand, precision), hidden_operand = operand(hidden, precision);
    const auto previous = hidden.contiguous(), gates_in = input_gates.contiguous();
    const bool bias_in_pass = gates_take_bias(gates_in, previous, bias_hh);
    GateBuffers gates{torch::empty({batch, 2 * h}, options), torch::empty({batch, h}, options),
                      bias_in_pass ? torch::empty({batch, 3 * h}, options) : bias_rows(bias_hh, batch, 3 * h, options)};
    gemm(hidden_operand, false, w, true, bias_in_pass ? 0.0f : 1.0f, gates.hidden_gates);
    auto next = torch::empty({batch, h}, options);
    gates_forward(gates_in, gates, previous, next, bias_in_pass ? bias_hh : Tensor());
    ctx->saved_data["hidden"] = previous;
    ctx->saved_data["hidden_operand"] = hidden_operand;
    ctx->saved_data["w"] = w;
    ctx->saved_data["rz"] = gates.reset_update;
    ctx->saved_data["n"] = gates.candidate;
    ctx->saved_data["gh"] = gates.hidden_gates;
    ctx->saved_data["shared_gradient"] = shared_gradient;
    return next;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto hidden = ctx->saved_data["hidden"].toTensor(), w = ctx->saved_data["w"].toTensor();
    const GateBuffers gates{ctx->saved_data["rz"].toTensor(), ctx->saved_data["n"].toTensor(),
                            ctx->saved_data["gh"].toTensor()};
    const int64_t batch = hidden.size(0), h = hidden.size(1);
    const auto options = hidden.options();
    const bool wants_bias = ctx->needs_input_grad(3);
    GateGradients gate_gradients{torch::empty({batch, 3 * h}, options),
                                 torch::empty({batch, 3 * h}, options.dtype(w.dtype())),
                                 wants_bias ? bias_blocks(batch, 3 * h, options) : Tensor(),
                                 torch::empty({batch, h}, options)};
    gates_backward(grads[0].contiguous(), Tensor(), gates, hidden, gate_gradients);
    const auto& dgh_operand = gate_gradients.d_hidden_gates;  // in the GEMM's precision already
    gemm(dgh_operand, false, w, false, 1.0f, gate_gradients.d_hidden);  // += d gh W_hh
    Tensor d_weight;
    if (ctx->needs_input_grad(2)) {
      const auto hidden_operand = ctx->saved_data["hidden_operand"].toTensor();
      d_weight = weight_gradient(ctx->saved_data["shared_gradient"].toTensor(), {3 * h, h}, hidden.options(),
                                 [&](Tensor& out, float beta) {
                                   gemm(dgh_operand, true, hidden_operand, false, beta, out);
                                 });
    }
    return {gate_gradients.d_input_gates, gate_gradients.d_hidden, d_weight,
            wants_bias ? gate_gradients.d_bias_blocks.sum(0) : Tensor(), Tensor(), Tensor()};
  }
};

struct GRULayerFunction : torch::autograd::Function<GRULayerFunction> {
  // input_gates (T, B, 3H), initial hidden (B, H) -> hidden states (T, B, H)
  static Tensor forward(AutogradContext* ctx, const Tensor& input_gates, const Tensor& initial_hidden,
                        const Tensor& weight_hh, const Tensor& bias_hh) {
    const GemmPrecision precision = gemm_precision();
    const int64_t frames = input_gates.size(0), batch = initial_hidden.size(0), h = initial_hidden.size(1);
    const auto options = initial_hidden.options();
    auto w = operand(weight_hh, precision);
    auto states = torch::empty({frames, batch, h}, options);
    auto reset_update = torch::empty({frames, batch, 2 * h}, options);
    auto candidate = torch::empty({frames, batch, h}, options);
    auto hidden_gates = torch::empty({frames, batch, 3 * h}, options);
    const auto gates_in = input_gates.contiguous();
    const auto initial = initial_hidden.contiguous();
    const bool bias_in_pass = gates_take_bias(gates_in, initial, bias_hh);
    if (!bias_in_pass) {
      if (bias_hh.numel() > 0) hidden_gates.copy_(bias_hh.expand({frames, batch, 3 * h}));
      else hidden_gates.zero_();
    }
    for (int64_t t = 0; t < frames; ++t) {
      const Tensor previous = t == 0 ? initial : states[t - 1];
      GateBuffers gates{reset_update[t], candidate[t], hidden_gates[t]};
      gemm(operand(previous, precision), false, w, true, bias_in_pass ? 0.0f : 1.0f, gates.hidden_gates);
      auto next = states[t];
      gates_forward(gates_in[t], gates, previous, next, bias_in_pass ? bias_hh : Tensor());
    }
    ctx->saved_data["initial"] = initial;
    // detach(): the saved alias must not carry this node as its grad_fn (a reference cycle).
    ctx->saved_data["states"] = states.detach();
    ctx->saved_data["w"] = w;
    ctx->saved_data["rz"] = reset_update;
    ctx->saved_data["n"] = candidate;
    ctx->saved_data["gh"] = hidden_gates;
    return states;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto initial = ctx->saved_data["initial"].toTensor(), states = ctx->saved_data["states"].toTensor();
    const auto w = ctx->saved_data["w"].toTensor();
    const auto reset_update = ctx->saved_data["rz"].toTensor(), candidate = ctx->saved_data["n"].toTensor();
    const auto hidden_gates = ctx->saved_data["gh"].toTensor();
    const GemmPrecision precision = precision_of(w);
    const int64_t frames = states.size(0), batch = states.size(1), h = states.size(2);
    const auto options = states.options();
    const auto d_states = grads[0].contiguous();
    const bool wants_bias = ctx->needs_input_grad(3);
    auto d_input_gates = torch::empty({frames, batch, 3 * h}, options);
    // In the GEMMs' precision: each frame's product and the weight's one product take it as it is.
    auto d_hidden_gates = torch::empty({frames, batch, 3 * h}, options.dtype(w.dtype()));
    // Every frame's d gh adds into the same blocks: the bias gradient is their sum.
    auto d_bias_blocks = wants_bias ? bias_blocks(batch, 3 * h, options) : Tensor();
    // d loss / d h_t through the later frames, (B, H). Frame t reads the buffer frame t + 1 wrote
    // and writes the other one.
    Tensor d_carry;
    Tensor carry_buffers[2] = {torch::empty({batch, h}, states.options()), torch::empty({batch, h}, states.options())};
    for (int64_t t = frames - 1; t >= 0; --t) {
      const Tensor previous = t == 0 ? initial : states[t - 1];
      GateBuffers gates{reset_update[t], candidate[t], hidden_gates[t]};
      GateGradients gate_gradients{d_input_gates[t], d_hidden_gates[t], d_bias_blocks, carry_buffers[t % 2]};
      gates_backward(d_states[t], d_carry, gates, previous, gate_gradients);
      gemm(gate_gradients.d_hidden_gates, false, w, false, 1.0f, gate_gradients.d_hidden);  // += d gh W_hh
      d_carry = gate_gradients.d_hidden;
    }
    // The weight's gradient over all frames at once: d gh (T*B, 3H)^T h_{t-1} (T*B, H).
    auto previous_states = torch::cat({initial.unsqueeze(0), states.narrow(0, 0, frames - 1)}, 0).view({-1, h});
    auto d_gh_flat = d_hidden_gates.view({-1, 3 * h});
    auto d_weight = torch::empty({3 * h, h}, options);
    gemm(d_gh_flat, true, operand(previous_states, precision), false, 0.0f, d_weight);
    return {d_input_gates, d_carry, d_weight, wants_bias ? d_bias_blocks.sum(0) : Tensor()};
  }
};

// The widest row the fused normalise-and-activate takes (its backward keeps one row on the stack).
constexpr int64_t kMaxNormChannels = 256;

// Rows [row_begin, row_end) of x (N, C): writes y and, for the backward, x_hat = (x - mean) / sigma
// and 1 / sigma per row. Plain loops over a short row, which the compiler vectorises.
void norm_activate_rows(int64_t row_begin, int64_t row_end, int64_t channels, const float* __restrict x,
                        const float* __restrict weight, const float* __restrict bias, float eps, float slope,
                        float* __restrict y, float* __restrict x_hat, float* __restrict inverse_sigma) {
  for (int64_t row = row_begin; row < row_end; ++row) {
    const float* in = x + row * channels;
    float *out = y + row * channels, *normalised = x_hat + row * channels;
    float sum = 0.0f;
    for (int64_t c = 0; c < channels; ++c) sum += in[c];
    const float mean = sum / channels;
    float squares = 0.0f;
    for (int64_t c = 0; c < channels; ++c) squares += (in[c] - mean) * (in[c] - mean);
    const float inverse = 1.0f / std::sqrt(squares / channels + eps);  // biased variance, as LayerNorm
    inverse_sigma[row] = inverse;
    for (int64_t c = 0; c < channels; ++c) {
      normalised[c] = (in[c] - mean) * inverse;
      const float pre = normalised[c] * weight[c] + bias[c];
      out[c] = pre > 0.0f ? pre : pre * slope;
    }
  }
}

// The backward of rows [row_begin, row_end): writes dx and adds the rows' weight and bias
// gradients into d_weight and d_bias (double, C each).
void norm_activate_rows_backward(int64_t row_begin, int64_t row_end, int64_t channels, const float* __restrict dy,
                                 const float* __restrict x_hat, const float* __restrict inverse_sigma,
                                 const float* __restrict weight, const float* __restrict bias, float slope,
                                 float* __restrict dx, double* __restrict d_weight, double* __restrict d_bias) {
  float d_normalised[kMaxNormChannels];
  for (int64_t row = row_begin; row < row_end; ++row) {
    const float *upstream = dy + row * channels, *normalised = x_hat + row * channels;
    float* d_in = dx + row * channels;
    float d_mean = 0.0f, d_projection = 0.0f;  // sums of d x_hat and of d x_hat * x_hat
    for (int64_t c = 0; c < channels; ++c) {
      const float pre = normalised[c] * weight[c] + bias[c];
      const float d_pre = pre > 0.0f ? upstream[c] : upstream[c] * slope;
      d_weight[c] += d_pre * normalised[c];
      d_bias[c] += d_pre;
      d_normalised[c] = d_pre * weight[c];
      d_mean += d_normalised[c];
      d_projection += d_normalised[c] * normalised[c];
    }
    d_mean /= channels;
    d_projection /= channels;
    for (int64_t c = 0; c < channels; ++c)
      d_in[c] = inverse_sigma[row] * (d_normalised[c] - d_mean - normalised[c] * d_projection);
  }
}

#ifdef POSEGEN_FUSED_GATES
// The same two passes for rows of exactly 16 channels (the MS-GCN's C), a row one AVX-512
// register: the plain loops above cannot vectorise their sums (the compiler keeps a float sum's
// order), and at 16 channels their scalar sums and the backward's double accumulators per element
// were about a tenth of the `proposed-plus` step. The backward sums the weight and bias gradients in
// float lanes over blocks of kNormRowBlock rows and adds each block's sum into the double totals.
constexpr int64_t kNormRowBlock = 64;

__attribute__((target("avx512f"))) void norm_activate_rows16(int64_t row_begin, int64_t row_end,
                                                             const float* __restrict x, const float* __restrict weight,
                                                             const float* __restrict bias, float eps, float slope,
                                                             float* __restrict y, float* __restrict x_hat,
                                                             float* __restrict inverse_sigma) {
  const __m512 gamma = _mm512_loadu_ps(weight), beta = _mm512_loadu_ps(bias), leak = _mm512_set1_ps(slope);
  const __m512 zero = _mm512_setzero_ps();
  for (int64_t row = row_begin; row < row_end; ++row) {
    const __m512 in = _mm512_loadu_ps(x + row * 16);
    const __m512 centred = _mm512_sub_ps(in, _mm512_set1_ps(_mm512_reduce_add_ps(in) / 16.0f));
    const float variance = _mm512_reduce_add_ps(_mm512_mul_ps(centred, centred)) / 16.0f;  // biased, as LayerNorm
    const float inverse = 1.0f / std::sqrt(variance + eps);
    inverse_sigma[row] = inverse;
    const __m512 normalised = _mm512_mul_ps(centred, _mm512_set1_ps(inverse));
    _mm512_storeu_ps(x_hat + row * 16, normalised);
    const __m512 pre = _mm512_fmadd_ps(normalised, gamma, beta);
    const __mmask16 negative = _mm512_cmp_ps_mask(pre, zero, _CMP_NGT_UQ);
    _mm512_storeu_ps(y + row * 16, _mm512_mask_mul_ps(pre, negative, pre, leak));
  }
}

__attribute__((target("avx512f"))) void norm_activate_rows16_backward(
    int64_t row_begin, int64_t row_end, const float* __restrict dy, const float* __restrict x_hat,
    const float* __restrict inverse_sigma, const float* __restrict weight, const float* __restrict bias, float slope,
    float* __restrict dx, double* __restrict d_weight, double* __restrict d_bias) {
  const __m512 gamma = _mm512_loadu_ps(weight), beta = _mm512_loadu_ps(bias), leak = _mm512_set1_ps(slope);
  const __m512 zero = _mm512_setzero_ps();
  for (int64_t block = row_begin; block < row_end; block += kNormRowBlock) {
    __m512 block_d_weight = zero, block_d_bias = zero;
    for (int64_t row = block; row < std::min(row_end, block + kNormRowBlock); ++row) {
      const __m512 upstream = _mm512_loadu_ps(dy + row * 16), normalised = _mm512_loadu_ps(x_hat + row * 16);
      const __mmask16 negative = _mm512_cmp_ps_mask(_mm512_fmadd_ps(normalised, gamma, beta), zero, _CMP_NGT_UQ);
      const __m512 d_pre = _mm512_mask_mul_ps(upstream, negative, upstream, leak);
      block_d_weight = _mm512_fmadd_ps(d_pre, normalised, block_d_weight);
      block_d_bias = _mm512_add_ps(block_d_bias, d_pre);
      const __m512 d_normalised = _mm512_mul_ps(d_pre, gamma);
      const float d_mean = _mm512_reduce_add_ps(d_normalised) / 16.0f;
      const float d_projection = _mm512_reduce_add_ps(_mm512_mul_ps(d_normalised, normalised)) / 16.0f;
      // inverse_sigma * (d_normalised - d_mean - normalised * d_projection)
      const __m512 centred = _mm512_sub_ps(d_normalised, _mm512_set1_ps(d_mean));
      _mm512_storeu_ps(dx + row * 16, _mm512_mul_ps(_mm512_set1_ps(inverse_sigma[row]),
                                                    _mm512_fnmadd_ps(normalised, _mm512_set1_ps(d_projection), centred)));
    }
    float sums[32];
    _mm512_storeu_ps(sums, block_d_weight);
    _mm512_storeu_ps(sums + 16, block_d_bias);
    for (int c = 0; c < 16; ++c) d_weight[c] += sums[c], d_bias[c] += sums[16 + c];
  }
}
#endif

// Rows [row_begin, row_end) forward (norm_activate_rows), by the 16-lane pass where it serves.
void norm_activate(int64_t row_begin, int64_t row_end, int64_t channels, const float* x, const float* weight,
                   const float* bias, float eps, float slope, float* y, float* x_hat, float* inverse_sigma) {
#ifdef POSEGEN_FUSED_GATES
  if (channels == 16 && fused_gates_available())
    return norm_activate_rows16(row_begin, row_end, x, weight, bias, eps, slope, y, x_hat, inverse_sigma);
#endif
  norm_activate_rows(row_begin, row_end, channels, x, weight, bias, eps, slope, y, x_hat, inverse_sigma);
}

// Rows [row_begin, row_end) backward (norm_activate_rows_backward), likewise.
void norm_activate_backward(int64_t row_begin, int64_t row_end, int64_t channels, const float* dy,
                            const float* x_hat, const float* inverse_sigma, const float* weight, const float* bias,
                            float slope, float* dx, double* d_weight, double* d_bias) {
#ifdef POSEGEN_FUSED_GATES
  if (channels == 16 && fused_gates_available())
    return norm_activate_rows16_backward(row_begin, row_end, dy, x_hat, inverse_sigma, weight, bias, slope, dx,
                                         d_weight, d_bias);
#endif
  norm_activate_rows_backward(row_begin, row_end, channels, dy, x_hat, inverse_sigma, weight, bias, slope, dx,
                              d_weight, d_bias);
}

struct LayerNormLeakyReLU : torch::autograd::Function<LayerNormLeakyReLU> {
  // x (N, C), weight and bias (C) -> (N, C)
  static Tensor forward(AutogradContext* ctx, const Tensor& x, const Tensor& weight, const Tensor& bias, double eps,
                        double slope) {
    const auto input = x.contiguous(), gamma = weight.contiguous(), beta = bias.contiguous();
    const int64_t rows = input.size(0), channels = input.size(1);
    auto y = torch::empty_like(input), x_hat = torch::empty_like(input);
    auto inverse_sigma = torch::empty({rows}, input.options());
    at::parallel_for(0, rows, /*grain_size=*/256, [&](int64_t begin, int64_t end) {
      norm_activate(begin, end, channels, input.data_ptr<float>(), gamma.data_ptr<float>(), beta.data_ptr<float>(),
                    static_cast<float>(eps), static_cast<float>(slope), y.data_ptr<float>(), x_hat.data_ptr<float>(),
                    inverse_sigma.data_ptr<float>());
    });
    ctx->saved_data["x_hat"] = x_hat;
    ctx->saved_data["inverse_sigma"] = inverse_sigma;
    ctx->saved_data["weight"] = gamma;
    ctx->saved_data["bias"] = beta;
    ctx->saved_data["slope"] = slope;
    return y;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto x_hat = ctx->saved_data["x_hat"].toTensor(), inverse_sigma = ctx->saved_data["inverse_sigma"].toTensor();
    const auto weight = ctx->saved_data["weight"].toTensor(), bias = ctx->saved_data["bias"].toTensor();
    const float slope = static_cast<float>(ctx->saved_data["slope"].toDouble());
    const auto dy = grads[0].contiguous();
    const int64_t rows = x_hat.size(0), channels = x_hat.size(1);
    auto dx = torch::empty_like(x_hat);
    // Each chunk of rows sums its own weight and bias gradients; a fixed chunking (by thread
    // count, not by scheduling) keeps the result the same from run to run.
    const int64_t chunks = std::max<int64_t>(1, std::min<int64_t>(at::get_num_threads(), rows / 256));
    auto partial = torch::zeros({chunks, 2, channels}, x_hat.options().dtype(torch::kFloat64));
    at::parallel_for(0, chunks, /*grain_size=*/1, [&](int64_t begin, int64_t end) {
      for (int64_t chunk = begin; chunk < end; ++chunk) {
        double* sums = partial[chunk].data_ptr<double>();
        norm_activate_backward(rows * chunk / chunks, rows * (chunk + 1) / chunks, channels, dy.data_ptr<float>(),
                               x_hat.data_ptr<float>(), inverse_sigma.data_ptr<float>(), weight.data_ptr<float>(),
                               bias.data_ptr<float>(), slope, dx.data_ptr<float>(), sums, sums + channels);
      }
    });
    const auto sums = partial.sum(0).to(torch::kFloat32);  // (2, C)
    return {dx, sums[0], sums[1], Tensor(), Tensor()};
  }
};

// tanh over `count` floats in place: libmvec's 16 lanes where the fused passes run, else std::tanh.
void tanh_in_place(float* values, int64_t count) {
#ifdef POSEGEN_FUSED_GATES
  if (fused_gates_available()) return apply_in_place(values, count, Transcendental::tanh);
#endif
  for (int64_t i = 0; i < count; ++i) values[i] = std::tanh(values[i]);
}

// y (N, C - first) = tanh(x[:, first:]), x (N, C) contiguous.
struct TanhColumns : torch::autograd::Function<TanhColumns> {
  static Tensor forward(AutogradContext* ctx, const Tensor& x, int64_t first) {
    auto y = torch::empty({x.size(0), x.size(1) - first}, x.options());
    y.copy_(x.narrow(1, first, x.size(1) - first));
    tanh_in_place(y.data_ptr<float>(), y.numel());
    // detach(): y is this node's output, and saved as itself it would hold the node (a cycle).
    ctx->saved_data["y"] = y.detach();
    ctx->saved_data["first"] = first;
    return y;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto y = ctx->saved_data["y"].toTensor();
    const int64_t first = ctx->saved_data["first"].toInt();
    auto dx = torch::zeros({y.size(0), y.size(1) + first}, y.options());
    dx.narrow(1, first, y.size(1)).copy_(grads[0] * (1 - y * y));
    return {dx, Tensor()};
  }
};

// out (N, first + K) = [x[:, :first], scale * tanh(rotations)], x (N, C), rotations (N, K).
struct KeepThenScaledTanh : torch::autograd::Function<KeepThenScaledTanh> {
  static Tensor forward(AutogradContext* ctx, const Tensor& x, int64_t first, const Tensor& rotations, double scale) {
    const int64_t rows = x.size(0), squashed = rotations.size(1);
    auto out = torch::empty({rows, first + squashed}, x.options());
    auto tanh_values = torch::empty({rows, squashed}, rotations.options());
    tanh_values.copy_(rotations);
    tanh_in_place(tanh_values.data_ptr<float>(), tanh_values.numel());
    out.narrow(1, 0, first).copy_(x.narrow(1, 0, first));
    out.narrow(1, first, squashed).copy_(tanh_values).mul_(scale);
    ctx->saved_data["tanh"] = tanh_values;
    ctx->saved_data["first"] = first;
    ctx->saved_data["width"] = x.size(1);
    ctx->saved_data["scale"] = scale;
    return out;
  }

  static variable_list backward(AutogradContext* ctx, variable_list grads) {
    const auto tanh_values = ctx->saved_data["tanh"].toTensor();
    const int64_t first = ctx->saved_data["first"].toInt(), width = ctx->saved_data["width"].toInt();
    const double scale = ctx->saved_data["scale"].toDouble();
    const auto& d_out = grads[0];
    auto dx = torch::zeros({d_out.size(0), width}, d_out.options());
    dx.narrow(1, 0, first).copy_(d_out.narrow(1, 0, first));
    auto d_rotations = d_out.narrow(1, first, tanh_values.size(1)) * (scale * (1 - tanh_values * tanh_values));
    return {dx, Tensor(), d_rotations, Tensor()};
  }
};

}  // namespace

torch::Tensor layer_norm_leaky_relu(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias,
                                    double eps, double negative_slope) {
  const int64_t channels = x.size(-1);
  const bool fused = fused_passes_wanted && dense_route({&x, &weight, &bias}) && weight.defined() && bias.defined() &&
                     channels <= kMaxNormChannels && x.numel() > 0;
  if (!fused)
    return torch::leaky_relu(torch::layer_norm(x, {channels}, weight, bias, eps), negative_slope);
  return LayerNormLeakyReLU::apply(x.reshape({-1, channels}), weight, bias, eps, negative_slope).view(x.sizes());
}

torch::Tensor tanh_columns(const torch::Tensor& x, int64_t first) {
  if (!fused_passes_wanted || !dense_route({&x}) || x.dim() != 2)
    return torch::tanh(x.narrow(-1, first, x.size(-1) - first));
  return TanhColumns::apply(x.contiguous(), first);
}

torch::Tensor keep_then_scaled_tanh(const torch::Tensor& x, int64_t first, const torch::Tensor& rotations,
                                    double scale) {
  if (!fused_passes_wanted || !dense_route({&x, &rotations}) || x.dim() != 2)
    return torch::cat({x.narrow(-1, 0, first), torch::tanh(rotations) * scale}, -1);
  return KeepThenScaledTanh::apply(x, first, rotations, scale);
}

GemmPrecision gemm_precision_from_name(const std::string& name, const std::string& source) {
  if (name == "fp32") return GemmPrecision::fp32;
  if (name != "bf16" && name != "auto") fail(source, "unknown precision '" + name + "' (use fp32, bf16 or auto)");
  // Probe once: oneDNN reports "unimplemented" on CPUs without AVX-512 bf16 support.
  static const dnnl_status_t probe = [] {
    const uint16_t one = 0x3f80;  // 1.0 in bf16
    float out = 0.0f;
    return dnnl_gemm_bf16bf16f32('N', 'N', 1, 1, 1, 1.0f, &one, 1, &one, 1, 0.0f, &out, 1);
  }();
  // On plain AVX-512 oneDNN emulates the bf16 products (no gain expected over fp32), so "auto" is fp32 there.
  if (name == "auto")
    return probe == dnnl_success && __builtin_cpu_supports("avx512bf16") ? GemmPrecision::bf16 : GemmPrecision::fp32;
  if (probe != dnnl_success)
    fail(source, "bf16 needs a CPU with AVX-512 (oneDNN's bf16 GEMM reports status " +
                     std::to_string(static_cast<int>(probe)) + " here); use fp32");
  return GemmPrecision::bf16;
}

std::string gemm_precision_name(GemmPrecision precision) {
  return precision == GemmPrecision::bf16 ? "bf16" : "fp32";
}

GemmPrecision gemm_precision() { return current_precision; }

GemmPrecisionScope::GemmPrecisionScope(GemmPrecision precision) : previous(current_precision) {
  current_precision = precision;
}
GemmPrecisionScope::~GemmPrecisionScope() { current_precision = previous; }

bool fused_gates_available() {
#ifdef POSEGEN_FUSED_GATES
  return cpu_has_avx512();
#else
  return false;
#endif
}

SharedWeightGradients::SharedWeightGradients() : previous(shared_weight_scope) { shared_weight_scope = this; }
SharedWeightGradients::~SharedWeightGradients() { shared_weight_scope = previous; }

FusedPassesScope::FusedPassesScope(bool enabled) : previous(fused_passes_wanted) { fused_passes_wanted = enabled; }
FusedPassesScope::~FusedPassesScope() { fused_passes_wanted = previous; }

bool dense_route(std::initializer_list<const torch::Tensor*> tensors) {
  for (const torch::Tensor* tensor : tensors)
    if (tensor->defined() && (!tensor->device().is_cpu() || tensor->scalar_type() != torch::kFloat32)) return false;
  return true;
}

torch::Tensor bf16_rounded(const torch::Tensor& tensor) {
  if (!dense_route({&tensor})) return tensor.to(torch::kBFloat16).contiguous();
  const auto source = tensor.contiguous();
  auto out = torch::empty(source.sizes(), source.options().dtype(torch::kBFloat16));
  const float* in = source.data_ptr<float>();
  auto* bits = reinterpret_cast<uint16_t*>(out.data_ptr());
  at::parallel_for(0, source.numel(), /*grain_size=*/1 << 15, [&](int64_t begin, int64_t end) {
    round_to_bf16(in + begin, bits + begin, end - begin);
  });
  return out;
}

torch::Tensor dense_linear(const torch::Tensor& input, const torch::Tensor& weight, const torch::Tensor& bias) {
  if (!dense_route({&input, &weight, &bias}) || input.dim() < 1) return torch::linear(input, weight, bias);
  const int64_t in_features = input.size(-1), out_features = weight.size(0);
  const auto shared = product_weight(weight);
  auto out = DenseProduct::apply(input.reshape({-1, in_features}), shared.weight, bias_or_empty(bias, input),
                                 /*linear_weight=*/true, shared.gradient, shared.operand);
  std::vector<int64_t> shape = input.sizes().vec();
  shape.back() = out_features;
  return out.view(shape);
}

torch::Tensor dense_addmm(const torch::Tensor& bias, const torch::Tensor& input, const torch::Tensor& matrix) {
  if (!dense_route({&bias, &input, &matrix})) return torch::addmm(bias, input, matrix);
  const auto shared = product_weight(matrix);
  return DenseProduct::apply(input, shared.weight, bias_or_empty(bias, input), /*linear_weight=*/false, shared.gradient,
                             shared.operand);
}

torch::Tensor gru_cell_from_gates(const torch::Tensor& input_gates, const torch::Tensor& hidden,
                                  const torch::Tensor& weight_hh, const torch::Tensor& bias_hh) {
  const auto shared = product_weight(weight_hh);
  return GRUCellFunction::apply(input_gates, hidden, shared.weight, bias_or_empty(bias_hh, hidden), shared.gradient,
                                shared.operand);
}

torch::Tensor gru_layer_from_gates(const torch::Tensor& input_gates, const torch::Tensor& initial_hidden,
                                   const torch::Tensor& weight_hh, const torch::Tensor& bias_hh) {
  return GRULayerFunction::apply(input_gates, initial_hidden, weight_hh, bias_or_empty(bias_hh, initial_hidden));
}

}  // namespace posegen
