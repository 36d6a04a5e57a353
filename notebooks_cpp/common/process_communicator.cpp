#include "process_communicator.hpp"

#include <cstdlib>
#include <iostream>
#include <limits>
#include <stdexcept>
#include <vector>

#if defined(CCMKIT_NOTEBOOK_MPI)
#include <mpi.h>
#endif

namespace ccmkit::notebooks::campaign {

namespace {

bool launched_by_mpi() {
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE", "PMIX_RANK", "PMI_RANK"})
    if (std::getenv(v)) return true;
  return false;
}

#if defined(CCMKIT_NOTEBOOK_MPI)
class MpiWorld final : public Communicator {
 public:
  MpiWorld() {
    MPI_Comm_rank(MPI_COMM_WORLD, &rank_);
    MPI_Comm_size(MPI_COMM_WORLD, &size_);
  }
  int rank() const override { return rank_; }
  int size() const override { return size_; }
  std::vector<std::string> gather_to_root(const std::string& text) const override {
    if (text.size() > static_cast<std::size_t>(std::numeric_limits<int>::max()))
      throw std::runtime_error("campaign: records of rank " + std::to_string(rank_) + " exceed 2 GiB; use fewer seeds per run");
    int len = static_cast<int>(text.size());
    std::vector<int> lens(rank_ == 0 ? static_cast<std::size_t>(size_) : 0);
    MPI_Gather(&len, 1, MPI_INT, lens.data(), 1, MPI_INT, 0, MPI_COMM_WORLD);
    std::vector<int> offsets(lens.size());
    long long total = 0;
    for (std::size_t i = 0; i < lens.size(); ++i) {
      offsets[i] = static_cast<int>(total);
      total += lens[i];
    }
    if (total > std::numeric_limits<int>::max()) throw std::runtime_error("campaign: gathered records exceed 2 GiB");
    std::string all(static_cast<std::size_t>(total), '\0');
    MPI_Gatherv(text.data(), len, MPI_CHAR, all.data(), lens.data(), offsets.data(), MPI_CHAR, 0, MPI_COMM_WORLD);
    std::vector<std::string> out;
    for (std::size_t i = 0; i < lens.size(); ++i)
      out.push_back(all.substr(static_cast<std::size_t>(offsets[i]), static_cast<std::size_t>(lens[i])));
    return out;
  }
  void barrier() const override { MPI_Barrier(MPI_COMM_WORLD); }

 private:
  int rank_ = 0, size_ = 1;
};
#endif

}  // namespace

struct ProcessRun::Impl {
  bool mpi = false;
  std::unique_ptr<Communicator> world;
};

ProcessRun::ProcessRun([[maybe_unused]] int& argc, [[maybe_unused]] char**& argv) : impl_(std::make_unique<Impl>()) {
#if !defined(CCMKIT_NOTEBOOK_MPI)
  // Every rank of an mpirun would run every seed and write the same files: refuse.
  for (const char* v : {"OMPI_COMM_WORLD_SIZE", "PMI_SIZE"})
    if (const char* n = std::getenv(v); n && std::atoi(n) > 1)
      throw std::runtime_error(std::string("launched by an MPI launcher with ") + v + " = " + n +
                               ", but this program was built without MPI (CCMKIT_ENABLE_MPI=OFF); run it without "
                               "mpirun, or split the seeds with --shard i/n");
#else
  if (launched_by_mpi()) {
    int provided = 0;
    // Threads run seeds inside a rank; only the main thread calls MPI.
    MPI_Init_thread(&argc, &argv, MPI_THREAD_FUNNELED, &provided);
    impl_->mpi = true;
    impl_->world = std::make_unique<MpiWorld>();
  }
#endif
}

ProcessRun::~ProcessRun() {
#if defined(CCMKIT_NOTEBOOK_MPI)
  if (impl_->mpi) MPI_Finalize();
#endif
}

const Communicator& ProcessRun::communicator() const { return impl_->world ? *impl_->world : single_process(); }

std::string ProcessRun::describe() const {
  if (impl_->world) return "MPI, " + std::to_string(impl_->world->size()) + " rank(s)";
#if defined(CCMKIT_NOTEBOOK_MPI)
  return "single process (built with MPI, not launched by an MPI launcher)";
#else
  return "single process (built without MPI)";
#endif
}

void ProcessRun::abort(int code) const {
#if defined(CCMKIT_NOTEBOOK_MPI)
  if (impl_->mpi && impl_->world->size() > 1) MPI_Abort(MPI_COMM_WORLD, code);
#endif
  std::cout.flush();
  std::exit(code);
}

}  // namespace ccmkit::notebooks::campaign
