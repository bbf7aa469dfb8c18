// Owns the optimiser step: torch::optim::Adam's update, bit for bit, as one pass over each
// parameter instead of libtorch's nine elementwise ops (three of them allocating) and two
// state lookups by string key. At a2m's 463,000 weights in 30 tensors libtorch's step took
// about 3.5 ms, some 4% of a worker's bf16 step. Same state and checkpoints as the base class.
#pragma once
#include <torch/torch.h>

namespace posegen {

struct FusedAdam : torch::optim::Adam {
  using torch::optim::Adam::Adam;
  // Float32 CPU parameters with contiguous gradients take the one pass; any other parameter
  // (another device or dtype, amsgrad, a sparse gradient) goes through libtorch's own step.
  torch::Tensor step(LossClosure closure = nullptr) override;

 private:
  bool serves(const torch::Tensor& parameter) const;
};

}  // namespace posegen
