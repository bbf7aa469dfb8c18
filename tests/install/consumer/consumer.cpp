// Samples a model through the installed library as `posegen generate` does, so that
// check_install.sh can compare the two files bit for bit.
#include <iostream>

#include "data/npy.h"
#include "models/sampling.h"
#include "util/error.h"
#include "util/threads.h"

int main(int argc, char** argv) {
  if (argc != 3) {
    std::cerr << "usage: consumer MODEL_DIR OUT.npy\n";
    return 2;
  }
  try {
    posegen::set_thread_count(1);
    posegen::TrainedGenerator generator = posegen::load_generator_or_default(argv[1], torch::kCPU);
    posegen::SamplingRequest request;
    request.action = "boxing";
    request.count = 3;
    request.frames = 20;
    request.seed = 5;
    const posegen::SampledMotions sampled = posegen::sample_action_motions(generator, request);
    posegen::write_npy(argv[2], sampled.joints.flatten(-2).to(torch::kFloat32));  // (N, T, 3J)
    std::cout << sampled.action << " " << posegen::shape_string(sampled.joints.sizes()) << "\n";
  } catch (const posegen::Error& error) {
    std::cerr << error.what() << "\n";
    return 1;
  }
  return 0;
}
