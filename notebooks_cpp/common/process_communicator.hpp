#pragma once
// The process's Communicator for campaign.hpp: MPI_COMM_WORLD when this program was built with MPI
// (CCMKIT_ENABLE_MPI) and launched by mpirun/srun, the single process otherwise. Compiled into the
// program executables only (ccmkit_notebook_process), so the program libraries and their callers
// never see MPI. Not launched by an MPI launcher, a program does not call MPI_Init at all (no
// singleton start of the MPI runtime), so it runs unchanged on machines without one.

#include <memory>
#include <string>

#include "campaign.hpp"

namespace ccmkit::notebooks::campaign {

class ProcessRun {
 public:
  /// Initializes MPI when the environment shows an MPI launcher (OMPI_COMM_WORLD_SIZE, PMI_SIZE,
  /// PMIX_RANK) and the build has MPI; MPI_Finalize in the destructor.
  ProcessRun(int& argc, char**& argv);
  ~ProcessRun();
  ProcessRun(const ProcessRun&) = delete;
  ProcessRun& operator=(const ProcessRun&) = delete;

  const Communicator& communicator() const;
  /// "MPI, K ranks" or "single process (no MPI launcher)" / "(built without MPI)".
  std::string describe() const;
  /// Ends every process of the run with `code` (MPI_Abort under MPI; std::exit otherwise): for a
  /// program's main after an error, so the other ranks do not wait forever in a collective.
  [[noreturn]] void abort(int code) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace ccmkit::notebooks::campaign
