// Owns data-parallel training across processes on libtorch's own distributed engine (c10d):
// the Gloo process group with its TCPStore rendezvous, averaging gradients and logged losses
// over the group, and starting the local worker processes of `train --workers N`.
//
// Every worker draws the same global batch from the same seeded sampler and takes its own rows,
// so W workers compute the gradient of the batch one process would, in W parts.
#pragma once
#include <sys/types.h>

#include <cstdint>
#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace c10d {
class Store;
class ProcessGroupGloo;
class Work;
}  // namespace c10d

namespace posegen {

struct DistributedConfig {
  int workers = 1;         // --workers: local processes to start, this one being rank 0
  int rank = 0;            // --rank: this process's place in a group joined by hand
  int world_size = 1;      // --world-size
  std::string master;      // --master HOST:PORT: rank 0's rendezvous store
  int rendezvous_timeout = 180;  // --rendezvous-timeout: seconds to wait for every rank to arrive
};

class DataParallel {
 public:
  // Joins a group of `world_size` at `host`:`port`. Rank 0 serves the store there (port 0:
  // any free port) and calls `before_rendezvous(port)` once it listens, before waiting for the
  // others; that is where a local launch starts them.
  // Every rank must arrive within `rendezvous_timeout`; otherwise each fails naming the ranks that
  // did not.
  DataParallel(int rank, int world_size, const std::string& host, uint16_t port,
               const std::function<void(uint16_t)>& before_rendezvous = {},
               std::chrono::seconds rendezvous_timeout = std::chrono::seconds(180));
  ~DataParallel();
  int rank() const { return rank_; }
  int world_size() const { return world_size_; }
  // In place: the mean over the group of `buffer` (one contiguous tensor: a trainer keeps its
  // gradients in one, so the collective needs no gathering copy), in two halves so the caller can
  // work while the group exchanges: start_average hands the all-reduce to the group's thread and
  // returns; finish_average waits for it and divides by the group's size (`buffer` must not change
  // in between). One at a time.
  void start_average(const torch::Tensor& buffer);
  void finish_average();

 private:
  void run(const std::function<void()>& collective, const std::string& what);
  int rank_, world_size_;
  c10::intrusive_ptr<c10d::Store> store_;
  c10::intrusive_ptr<c10d::ProcessGroupGloo> group_;
  // The collective start_average left running, and its buffer.
  std::vector<torch::Tensor> pending_buffer_;
  c10::intrusive_ptr<c10d::Work> pending_;
};

// Fails, naming the option, unless `world_size` is at least 1 and `rank` lies in [0, world_size).
void check_rank(int rank, int world_size);
// Fails, naming --batch-size, unless the global batch splits evenly between `world_size` workers.
void check_batch_split(int batch_size, int world_size);

// HOST:PORT -> (host, port); fails naming `source` otherwise.
std::pair<std::string, uint16_t> parse_master(const std::string& address, const std::string& source);

// Starts `command` (argv; its first entry is the program's path) as a child process sharing this
// one's stdout and stderr; returns its pid. The child learns its parent's pid (an environment
// variable) for exit_with_parent.
pid_t start_worker(const std::vector<std::string>& command);
// In a worker that start_worker started: exits with one line (status 1) as soon as its parent has
// gone, so a worker never lingers after a killed launch. Elsewhere it does nothing.
void exit_with_parent();
// Waits for the children; fails naming the first that exited with a non-zero status or a signal.
void wait_for_workers(const std::vector<pid_t>& workers);
// Ends the children (SIGTERM) without waiting for a clean exit: used when rank 0 fails.
void stop_workers(const std::vector<pid_t>& workers);

}  // namespace posegen
