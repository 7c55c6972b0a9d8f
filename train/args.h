// Minimal `--name value` / `--name=value` parsing for the `trajpred` subcommands, each of which
// declares the flags it knows; an unknown or valueless flag is an error naming it.
#ifndef TRAJPRED_TRAIN_ARGS_H_
#define TRAJPRED_TRAIN_ARGS_H_

#include <map>
#include <string>
#include <vector>

#include "absl/status/statusor.h"

namespace trajpred {

struct FlagSpec {
  std::string name;  // without the dashes
  std::string help;
  std::string default_value;  // empty: no default
  bool repeatable = false;    // may be given several times; values collected in order
  bool boolean = false;       // takes no value
};

class Args {
 public:
  // Parses argv[first..argc) against `specs`. Bare words are collected as positionals.
  static absl::StatusOr<Args> Parse(int argc, char** argv, int first,
                                    const std::vector<FlagSpec>& specs);

  bool Has(const std::string& name) const { return values_.count(name) > 0; }
  // The last value given, or the default.
  std::string Get(const std::string& name) const;
  std::vector<std::string> GetAll(const std::string& name) const;
  absl::StatusOr<int64_t> GetInt(const std::string& name) const;
  absl::StatusOr<double> GetDouble(const std::string& name) const;
  const std::vector<std::string>& positionals() const { return positionals_; }

  // "  --name VALUE   help (default: …)" lines.
  static std::string Usage(const std::vector<FlagSpec>& specs);

 private:
  std::map<std::string, std::vector<std::string>> values_;
  std::map<std::string, std::string> defaults_;
  std::vector<std::string> positionals_;
};

}  // namespace trajpred

#endif  // TRAJPRED_TRAIN_ARGS_H_
