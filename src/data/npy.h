// Owns the .npy file format (NumPy format versions 1-3): reading into CPU
// tensors with strict validation, and atomic writing. Everything that touches
// a .npy file goes through here, so every malformed file gets the same clear,
// one-line error naming the file.
#pragma once
#include <string>
#include <vector>

#include <torch/torch.h>

namespace posegen {

// Reads little-endian, C-order float32 / float64 / int32 / int64 arrays. Float
// arrays must be finite. Throws posegen::Error("<path>: <problem>").
torch::Tensor read_npy(const std::string& path);
// Same, from bytes already in memory; `source` names them in errors (used by the fuzzer).
torch::Tensor parse_npy(const std::string& bytes, const std::string& source);

// Writes a CPU-convertible tensor (float32, float64, int64) as format 1.0, atomically.
void write_npy(const std::string& path, const torch::Tensor& tensor);

// Describes a shape like "(20, 60, 72)" for messages.
std::string shape_string(at::IntArrayRef shape);

}  // namespace posegen
