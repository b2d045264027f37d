#include "common/cli/cli_util.h"

#include <omp.h>

#include <algorithm>
#include <cctype>

namespace filmcolor {

std::vector<std::string> JoinNegativeValues(const std::vector<std::string>& args,
                                            const std::vector<std::string>& signed_options) {
  std::vector<std::string> out;
  for (std::size_t i = 0; i < args.size(); ++i) {
    const bool takes_signed = std::find(signed_options.begin(), signed_options.end(), args[i]) != signed_options.end();
    if (takes_signed && i + 1 < args.size() && args[i + 1].size() > 1 && args[i + 1][0] == '-' &&
        (std::isdigit(static_cast<unsigned char>(args[i + 1][1])) || args[i + 1][1] == '.')) {
      out.push_back(args[i] + "=" + args[i + 1]);
      ++i;
    } else {
      out.push_back(args[i]);
    }
  }
  return out;
}

std::string JoinArgs(const std::vector<std::string>& args) {
  std::string s;
  for (const auto& a : args) s += (s.empty() ? "" : " ") + a;
  return s;
}

void ApplyThreadCount(int requested, std::ostream& note, const std::string& program) {
  if (requested < 0) throw InputError("--threads: expected a count >= 0 (0 = all cores), got " + std::to_string(requested));
  if (requested == 0) return;
  const int most = kMaxThreadsPerCore * std::max(1, omp_get_num_procs());
  if (requested > most)
    note << program << ": --threads " << requested << " is more than " << kMaxThreadsPerCore << " per core; using "
         << most << "\n";
  omp_set_num_threads(std::min(requested, most));
}

}  // namespace filmcolor
