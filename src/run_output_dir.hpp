#pragma once
// The --out folder of `fleetmpc run` and `fleetmpc record`: which files a run writes there, and
// the check that keeps a new run's outputs from mixing with an old run's (or the user's files).
#include <string>
#include <vector>

namespace fleetmpc {

/// Every file a run writes into its --out folder: writeRunOutputs' and writeMapSlice's CSVs and
/// summary.json (and their .partial temporaries), and the PNGs of tools/plot_run.py.
const std::vector<std::string>& runOutputFiles();

/// Makes `dir` ready for a run's outputs before the run starts. A missing folder is created; an
/// empty one is used. A folder with anything in it is refused (InputError, exit 2: naming the
/// folder, a few of its entries and --force) unless `force`, which removes the runOutputFiles()
/// present there and nothing else, so no stale CSV of an earlier run reaches the new plots.
/// `command` names the subcommand in messages ("run", "record").
void prepareOutputDir(const std::string& dir, bool force, const std::string& command);

}  // namespace fleetmpc
