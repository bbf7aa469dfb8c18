#include "training/distributed.h"

#include <signal.h>
#include <spawn.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <thread>

#include <torch/csrc/distributed/c10d/ProcessGroupGloo.hpp>
#include <torch/csrc/distributed/c10d/TCPStore.hpp>

#include "util/error.h"

extern char** environ;

namespace posegen {
namespace {

// A step takes well under a second; a peer silent for this long has gone.
constexpr std::chrono::seconds kCollectiveTimeout{300};

std::string first_line(const std::string& text) { return text.substr(0, text.find('\n')); }

constexpr const char* kParentVariable = "POSEGEN_WORKER_PARENT";

// Every rank announces itself in the store, then waits until all have, up to `timeout`; Gloo's own
// rendezvous would wait without a word and then fail without naming who was missing.
void wait_for_every_rank(c10d::Store& store, int rank, int world_size, std::chrono::seconds timeout,
                         const std::string& where) {
  store.set("posegen/arrived/" + std::to_string(rank), std::vector<uint8_t>{1});
  std::vector<std::string> keys;
  for (int other = 0; other < world_size; ++other) keys.push_back("posegen/arrived/" + std::to_string(other));
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  while (!store.check(keys)) {
    if (std::chrono::steady_clock::now() >= deadline) {
      std::string missing;
      int count = 0;
      for (int other = 0; other < world_size; ++other)
        if (!store.check({keys[other]})) missing += (count++ ? ", " : "") + std::to_string(other);
      fail("worker group at " + where, (count > 1 ? "ranks " : "rank ") + missing + " did not arrive within " + std::to_string(timeout.count()) +
                                           " s (--rendezvous-timeout)");
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
}

}  // namespace

void check_rank(int rank, int world_size) {
  if (world_size < 1) fail("--world-size " + std::to_string(world_size), "must be at least 1");
  if (rank < 0 || rank >= world_size)
    fail("--rank " + std::to_string(rank), "must lie in [0, " + std::to_string(world_size) + ") for --world-size " +
                                               std::to_string(world_size));
}

void check_batch_split(int batch_size, int world_size) {
  if (batch_size % world_size != 0)
    fail("--batch-size " + std::to_string(batch_size),
         "must split evenly between the " + std::to_string(world_size) + " workers");
}

std::pair<std::string, uint16_t> parse_master(const std::string& address, const std::string& source) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0) fail(source, "expected HOST:PORT, got '" + address + "'");
  const std::string port_text = address.substr(colon + 1);
  char* end = nullptr;
  const long port = std::strtol(port_text.c_str(), &end, 10);
  if (port_text.empty() || *end != '\0' || port < 0 || port > 65535)
    fail(source, "port '" + port_text + "' is not a number in 0-65535");
  return {address.substr(0, colon), static_cast<uint16_t>(port)};
}

DataParallel::DataParallel(int rank, int world_size, const std::string& host, uint16_t port,
                           const std::function<void(uint16_t)>& before_rendezvous, std::chrono::seconds rendezvous_timeout)
    : rank_(rank), world_size_(world_size) {
  check_rank(rank, world_size);
  try {
    c10d::TCPStoreOptions options;
    options.port = port;
    options.isServer = rank == 0;
    options.numWorkers = world_size;
    options.waitWorkers = false;  // rank 0 starts the local workers first
    // A worker's first connection waits for rank 0's store within the same bound.
    options.timeout = std::chrono::duration_cast<std::chrono::milliseconds>(rendezvous_timeout);
    auto store = c10::make_intrusive<c10d::TCPStore>(host, options);
    if (rank == 0 && before_rendezvous) before_rendezvous(store->getPort());
    wait_for_every_rank(*store, rank, world_size, rendezvous_timeout, host + ":" + std::to_string(store->getPort()));
    store->setTimeout(std::chrono::duration_cast<std::chrono::milliseconds>(kCollectiveTimeout));
    store_ = store;
    auto group_options = c10d::ProcessGroupGloo::Options::create(
        std::chrono::duration_cast<std::chrono::milliseconds>(kCollectiveTimeout));
    // Loopback for a local group; otherwise the interface GLOO_SOCKET_IFNAME names, or the
    // address the host's name resolves to (Gloo's default).
    const char* interface = std::getenv("GLOO_SOCKET_IFNAME");
    if (interface && *interface) {
      group_options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForInterface(interface));
    } else if (host == "127.0.0.1" || host == "localhost") {
      group_options->devices.push_back(c10d::ProcessGroupGloo::createDeviceForHostname("127.0.0.1"));
    } else {
      group_options->devices.push_back(c10d::ProcessGroupGloo::createDefaultDevice());
    }
    group_options->threads = 1;
    group_ = c10::make_intrusive<c10d::ProcessGroupGloo>(store_, rank, world_size, group_options);
  } catch (const Error&) {
    throw;
  } catch (const std::exception& e) {
    fail("worker group at " + host + ":" + std::to_string(port), "could not form (" + first_line(e.what()) + ")");
  }
}

DataParallel::~DataParallel() = default;

void DataParallel::run(const std::function<void()>& collective, const std::string& what) {
  try {
    collective();
  } catch (const std::exception& e) {
    fail("worker group", what + " failed, a worker has probably stopped (" + first_line(e.what()) +
                             "); the run's last checkpoint is intact and --resume continues it");
  }
}

void DataParallel::start_average(const torch::Tensor& buffer) {
  if (pending_) fail("worker group", "an average was started before the last one finished");
  if (!buffer.is_contiguous()) fail("worker group", "averaging takes one contiguous buffer");
  if (world_size_ == 1 || buffer.numel() == 0) return;
  pending_buffer_ = {buffer};
  run([&] { pending_ = group_->allreduce(pending_buffer_); }, "averaging");
}

void DataParallel::finish_average() {
  if (!pending_) return;  // nothing to exchange (one worker, or an empty buffer)
  const auto work = std::move(pending_);
  run([&] { work->wait(); }, "averaging");
  pending_buffer_.at(0).div_(world_size_);
  pending_buffer_.clear();
}

pid_t start_worker(const std::vector<std::string>& command) {
  std::vector<char*> argv;
  for (const auto& argument : command) argv.push_back(const_cast<char*>(argument.c_str()));
  argv.push_back(nullptr);
  std::vector<std::string> environment_text = {std::string(kParentVariable) + "=" + std::to_string(getpid())};
  for (char** variable = environ; *variable; ++variable)
    if (std::strncmp(*variable, kParentVariable, std::strlen(kParentVariable)) != 0) environment_text.push_back(*variable);
  std::vector<char*> environment;
  for (auto& variable : environment_text) environment.push_back(variable.data());
  environment.push_back(nullptr);
  pid_t pid = 0;
  const int status = posix_spawn(&pid, command.at(0).c_str(), nullptr, nullptr, argv.data(), environment.data());
  if (status != 0) fail("--workers", "could not start a worker process (error " + std::to_string(status) + ")");
  return pid;
}

namespace {
void parent_gone(int) {
  static const char message[] = "posegen: error: --workers: this worker's launching process has gone; stopping\n";
  const ssize_t ignored = write(STDERR_FILENO, message, sizeof message - 1);
  (void)ignored;
  _exit(1);
}
}  // namespace

void exit_with_parent() {
  const char* parent = std::getenv(kParentVariable);
  if (!parent || !*parent) return;
  struct sigaction action {};
  action.sa_handler = parent_gone;
  sigaction(SIGUSR2, &action, nullptr);
  prctl(PR_SET_PDEATHSIG, SIGUSR2);
  if (std::to_string(getppid()) != parent) parent_gone(0);  // it went before the signal was armed
}

void wait_for_workers(const std::vector<pid_t>& workers) {
  std::string failure;
  for (size_t i = 0; i < workers.size(); ++i) {
    int status = 0;
    if (waitpid(workers[i], &status, 0) < 0) continue;
    const std::string name = "worker " + std::to_string(i + 1);
    if (WIFSIGNALED(status) && failure.empty()) failure = name + " was killed by signal " + std::to_string(WTERMSIG(status));
    if (WIFEXITED(status) && WEXITSTATUS(status) != 0 && failure.empty())
      failure = name + " exited with status " + std::to_string(WEXITSTATUS(status));
  }
  if (!failure.empty()) fail("--workers", failure);
}

void stop_workers(const std::vector<pid_t>& workers) {
  for (pid_t pid : workers) kill(pid, SIGTERM);
  for (pid_t pid : workers) waitpid(pid, nullptr, 0);
}

}  // namespace posegen
