#include "training/adam.h"

#include <cmath>

#include "models/dense.h"
#include "util/simd.h"

namespace posegen {
namespace {

// The factors of one step, each rounded to float as libtorch rounds a Scalar for a float kernel.
struct AdamFactors {
  float weight_decay, beta1, one_minus_beta1, beta2, one_minus_beta2, sqrt_bias_correction2, eps, negative_step_size;
};

// libtorch's sequence, one element at a time: grad.add(p, wd) is fma(p, wd, g) (its add kernel
// is a fused multiply-add); mul_ then add_ for the first moment; mul_ then addcmul_ for the
// second, which its AVX2 kernel contracts to fma((1 - beta2) g, g, v); sqrt, division by
// sqrt(bias_correction2), + eps; then p + (-step_size m) / denominator.
void adam_elements(int64_t begin, int64_t end, float* __restrict weights, const float* __restrict gradients,
                   float* __restrict first_moment, float* __restrict second_moment, const AdamFactors& f,
                   bool decay) {
  for (int64_t i = begin; i < end; ++i) {
    const float gradient = decay ? std::fma(weights[i], f.weight_decay, gradients[i]) : gradients[i];
    const float m = std::fma(gradient, f.one_minus_beta1, first_moment[i] * f.beta1);
    const float v = std::fma(f.one_minus_beta2 * gradient, gradient, second_moment[i] * f.beta2);
    const float denominator = std::sqrt(v) / f.sqrt_bias_correction2 + f.eps;
    weights[i] += f.negative_step_size * m / denominator;
    first_moment[i] = m;
    second_moment[i] = v;
  }
}

#ifdef POSEGEN_X86_INTRINSICS
// The same operations on 16 lanes (IEEE fma, sqrt and division round as their scalar forms).
__attribute__((target("avx512f"))) void adam_elements_avx512(int64_t count, float* weights, const float* gradients,
                                                             float* first_moment, float* second_moment,
                                                             const AdamFactors& f, bool decay) {
  const __m512 weight_decay = _mm512_set1_ps(f.weight_decay), beta1 = _mm512_set1_ps(f.beta1),
               one_minus_beta1 = _mm512_set1_ps(f.one_minus_beta1), beta2 = _mm512_set1_ps(f.beta2),
               one_minus_beta2 = _mm512_set1_ps(f.one_minus_beta2),
               sqrt_bias_correction2 = _mm512_set1_ps(f.sqrt_bias_correction2), eps = _mm512_set1_ps(f.eps),
               negative_step_size = _mm512_set1_ps(f.negative_step_size);
  int64_t i = 0;
  for (; i + 16 <= count; i += 16) {
    const __m512 w = _mm512_loadu_ps(weights + i);
    __m512 gradient = _mm512_loadu_ps(gradients + i);
    if (decay) gradient = _mm512_fmadd_ps(w, weight_decay, gradient);
    const __m512 m = _mm512_fmadd_ps(gradient, one_minus_beta1, _mm512_mul_ps(_mm512_loadu_ps(first_moment + i), beta1));
    const __m512 v = _mm512_fmadd_ps(_mm512_mul_ps(one_minus_beta2, gradient), gradient,
                                     _mm512_mul_ps(_mm512_loadu_ps(second_moment + i), beta2));
    const __m512 denominator = _mm512_add_ps(_mm512_div_ps(_mm512_sqrt_ps(v), sqrt_bias_correction2), eps);
    _mm512_storeu_ps(weights + i, _mm512_add_ps(w, _mm512_div_ps(_mm512_mul_ps(negative_step_size, m), denominator)));
    _mm512_storeu_ps(first_moment + i, m);
    _mm512_storeu_ps(second_moment + i, v);
  }
  adam_elements(i, count, weights, gradients, first_moment, second_moment, f, decay);
}
#endif

// A CPU float32 tensor (models/dense's route), defined, strided and contiguous.
bool dense_float(const torch::Tensor& tensor) {
  return tensor.defined() && dense_route({&tensor}) && tensor.layout() == torch::kStrided && tensor.is_contiguous();
}

std::string state_key(const torch::Tensor& parameter) {
  return c10::guts::to_string(parameter.unsafeGetTensorImpl());
}

}  // namespace

bool FusedAdam::serves(const torch::Tensor& parameter) const {
  if (!dense_float(parameter) || !dense_float(parameter.grad()) || parameter.grad().sizes() != parameter.sizes())
    return false;
  const auto found = state_.find(state_key(parameter));
  if (found == state_.end()) return true;
  const auto& state = static_cast<const torch::optim::AdamParamState&>(*found->second);
  return dense_float(state.exp_avg()) && dense_float(state.exp_avg_sq()) &&
         state.exp_avg().sizes() == parameter.sizes() && state.exp_avg_sq().sizes() == parameter.sizes();
}

torch::Tensor FusedAdam::step(LossClosure closure) {
  bool all_served = true;
  for (const auto& group : param_groups_) {
    if (static_cast<const torch::optim::AdamOptions&>(group.options()).amsgrad()) all_served = false;
    for (const auto& parameter : group.params())
      if (parameter.grad().defined() && !serves(parameter)) all_served = false;
  }
  if (!all_served) return torch::optim::Adam::step(closure);
  torch::NoGradGuard no_grad;
  torch::Tensor loss;
  if (closure) {
    at::AutoGradMode enable_grad(true);
    loss = closure();
  }
  for (auto& group : param_groups_) {
    const auto& options = static_cast<const torch::optim::AdamOptions&>(group.options());
    for (auto& parameter : group.params()) {
      if (!parameter.grad().defined()) continue;
      // The state libtorch's own step keeps, under its key, so either step can follow the other.
      const std::string key = state_key(parameter);
      auto found = state_.find(key);
      if (found == state_.end()) {
        auto fresh = std::make_unique<torch::optim::AdamParamState>();
        fresh->step(0);
        fresh->exp_avg(torch::zeros_like(parameter, torch::MemoryFormat::Preserve));
        fresh->exp_avg_sq(torch::zeros_like(parameter, torch::MemoryFormat::Preserve));
        found = state_.emplace(key, std::move(fresh)).first;
      }
      auto& state = static_cast<torch::optim::AdamParamState&>(*found->second);
      state.step(state.step() + 1);
      const double beta1 = std::get<0>(options.betas()), beta2 = std::get<1>(options.betas());
      const double bias_correction1 = 1 - std::pow(beta1, state.step());
      const double bias_correction2 = 1 - std::pow(beta2, state.step());
      const AdamFactors factors{static_cast<float>(options.weight_decay()),
                                static_cast<float>(beta1),
                                static_cast<float>(1 - beta1),
                                static_cast<float>(beta2),
                                static_cast<float>(1 - beta2),
                                static_cast<float>(std::sqrt(bias_correction2)),
                                static_cast<float>(options.eps()),
                                static_cast<float>(-(options.lr() / bias_correction1))};
      const bool decay = options.weight_decay() != 0;
      float* weights = parameter.data_ptr<float>();
      const float* gradients = parameter.grad().data_ptr<float>();
      float* first_moment = state.exp_avg().data_ptr<float>();
      float* second_moment = state.exp_avg_sq().data_ptr<float>();
#ifdef POSEGEN_X86_INTRINSICS
      if (cpu_has_avx512()) {
        adam_elements_avx512(parameter.numel(), weights, gradients, first_moment, second_moment, factors, decay);
        continue;
      }
#endif
      adam_elements(0, parameter.numel(), weights, gradients, first_moment, second_moment, factors, decay);
    }
  }
  return loss;
}

}  // namespace posegen
