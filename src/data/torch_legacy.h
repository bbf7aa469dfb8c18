// Owns reading PyTorch's legacy (pre-zip) `torch.save` files, such as the
// published Action2Motion classifiers, without Python: a small, bounded pickle
// machine for the opcodes torch.save emits, plus the raw storage section.
// The file is untrusted: every malformed, truncated or hostile input becomes a
// posegen::Error naming it, never a crash, a hang or a huge allocation.
#pragma once
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include <torch/torch.h>

namespace posegen {

// What a legacy torch.save file holds, flattened: every tensor and integer
// reachable through dicts from the top-level object, by '/'-joined key path
// ("model/recurrent.weight_ih_l0", "iteration"). Tensors are CPU copies.
struct LegacyContents {
  std::map<std::string, torch::Tensor> tensors;
  std::map<std::string, int64_t> integers;
  // The tensors under one top-level key ("model"), by their own names.
  std::map<std::string, torch::Tensor> state_dict(const std::string& key, const std::string& source) const;
};

LegacyContents parse_torch_legacy(const std::string& bytes, const std::string& source);
LegacyContents read_torch_legacy(const std::string& path);

}  // namespace posegen
