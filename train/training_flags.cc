#include "train/training_flags.h"

#include <algorithm>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "model/dataset/provenance.h"
#include "model/training/layer_groups.h"
#include "model/weights/model_file.h"
#include "train/shared_flags.h"
#include "util/decimal.h"

ABSL_FLAG(std::string, recipe, "paper",
          "paper (the paper's protocol) or improved (early stopping on validation vehicles, "
          "AdamW, mirror, neighbour noise); the flags below override its values");
// The flags a recipe sets are optional: unset, they take the recipe's value.
ABSL_FLAG(std::optional<int32_t>, epochs, std::nullopt,
          "passes over the training pieces, 1 to 100000 (recipe paper: 20; improved: 30, at "
          "most); 0 with --init: the init's weights as they are, evaluated like trained ones");
ABSL_FLAG(int32_t, batch, 8, "pieces per Adam step (1 to 65536)");
ABSL_FLAG(double, lr, 0.001, "Adam learning rate (positive, finite)");
ABSL_FLAG(std::optional<double>, validation, std::nullopt,
          "fraction of the training pieces held out as whole vehicles to validate after every "
          "epoch, in [0, 1) (recipe paper: 0; improved: 0.2)");
ABSL_FLAG(std::optional<int32_t>, early_stopping, std::nullopt,
          "patience: stop after this many epochs without a lower validation RMSE and keep the "
          "best epoch's weights; 0 keeps the last (recipe paper: 0; improved: 4; needs a "
          "validation set)");
ABSL_FLAG(std::optional<double>, weight_decay, std::nullopt,
          "AdamW's decoupled weight decay, as torch.optim.AdamW; 0 is Adam (recipe paper: 0; "
          "improved: 0.01)");
ABSL_FLAG(std::optional<bool>, mirror, std::nullopt,
          "true or false: mirror each training piece laterally with probability 1/2, x negated "
          "and the left and right lanes swapped (recipe paper: false; improved: true)");
ABSL_FLAG(std::optional<double>, neighbour_noise, std::nullopt,
          "sigma in feet of Gaussian noise added to the neighbours' history points (recipe "
          "paper: 0; improved: 1)");

ABSL_FLAG(std::string, output_base, "origin",
          "what the network's outputs are relative to: origin (the paper's: the future "
          "positions) or constant_velocity (the positions minus the ego's constant-velocity "
          "extrapolation, added back when serving; recorded in the weights)");
ABSL_FLAG(std::string, init, "",
          "weights file to start from instead of the random initialisation (same architecture; "
          "Adam's state starts fresh); its SHA-256 and provenance are recorded");
ABSL_FLAG(std::vector<std::string>, freeze, {},
          "layer groups left as they start (comma list of encoder, ego, interaction, decoder)");
ABSL_FLAG(std::vector<std::string>, lr_scale, {},
          "GROUP=FACTOR,...: the learning rate of a layer group times FACTOR, in (0, 1e6] "
          "(groups as --freeze)");

namespace trajpred {
namespace {

template <typename T>
T Value(const absl::Flag<std::optional<T>>& flag, T recipe_value) {
  return absl::GetFlag(flag).value_or(recipe_value);
}

absl::Status FlagError(absl::string_view flag, absl::string_view message) {
  return absl::InvalidArgumentError(absl::StrCat("--", flag, " ", message));
}

}  // namespace

absl::StatusOr<TrainOptions> TrainOptionsFromFlags() {
  const std::string recipe = absl::GetFlag(FLAGS_recipe);
  if (recipe != "paper" && recipe != "improved") {
    return FlagError("recipe", absl::StrCat("must be paper or improved, got '", recipe, "'"));
  }
  const bool improved = recipe == "improved";
  TrainOptions o;
  o.recipe = recipe;
  o.epochs = Value(FLAGS_epochs, improved ? 30 : 20);
  o.batch = absl::GetFlag(FLAGS_batch);
  o.lr = absl::GetFlag(FLAGS_lr);
  o.seed = absl::GetFlag(FLAGS_seed);
  o.validation_fraction = Value(FLAGS_validation, improved ? 0.2 : 0.0);
  o.early_stopping = Value(FLAGS_early_stopping, improved ? 4 : 0);
  o.weight_decay = Value(FLAGS_weight_decay, improved ? 0.01 : 0.0);
  o.mirror = Value(FLAGS_mirror, improved);
  o.neighbour_noise_ft = Value(FLAGS_neighbour_noise, improved ? 1.0 : 0.0);
  if (o.epochs == 0 && absl::GetFlag(FLAGS_init).empty()) {
    return FlagError("epochs", "0 needs --init (the weights to keep as they are)");
  }
  if (o.epochs < 0 || o.epochs > 100000) {
    return FlagError("epochs", absl::StrCat("must be between 0 and 100000, got ", o.epochs));
  }
  if (o.batch < 1 || o.batch > 65536) {
    return FlagError("batch", absl::StrCat("must be between 1 and 65536, got ", o.batch));
  }
  if (!std::isfinite(o.lr) || o.lr <= 0) {
    return FlagError("lr", absl::StrCat("must be positive and finite, got ", o.lr));
  }
  if (!(o.validation_fraction >= 0 && o.validation_fraction < 1)) {
    return FlagError("validation", absl::StrCat("must be in [0, 1), got ", o.validation_fraction));
  }
  if (o.early_stopping < 0 || o.early_stopping > 100000) {
    return FlagError("early_stopping",
                     absl::StrCat("must be between 0 and 100000, got ", o.early_stopping));
  }
  if (o.early_stopping > 0 && o.validation_fraction == 0) {
    return FlagError("early_stopping", "needs a validation set (--validation above 0)");
  }
  if (!std::isfinite(o.weight_decay) || o.weight_decay < 0 || o.lr * o.weight_decay >= 1) {
    return FlagError("weight_decay",
                     absl::StrCat("must be ≥ 0 with lr × weight_decay < 1, got ", o.weight_decay));
  }
  if (!std::isfinite(o.neighbour_noise_ft) || o.neighbour_noise_ft < 0) {
    return FlagError("neighbour_noise",
                     absl::StrCat("must be ≥ 0 feet and finite, got ", o.neighbour_noise_ft));
  }
  absl::StatusOr<OutputBase> base = ParseOutputBase(absl::GetFlag(FLAGS_output_base));
  if (!base.ok()) return FlagError("output_base", base.status().message());
  o.output_base = *base;
  const std::vector<std::string> groups = AllLayerGroups();
  auto check_group = [&](absl::string_view flag, const std::string& g) -> absl::Status {
    if (std::find(groups.begin(), groups.end(), g) == groups.end()) {
      return FlagError(flag, absl::StrCat("names no layer group: '", g, "' (the groups are ",
                                          absl::StrJoin(groups, ", "), ")"));
    }
    if (o.lr_scale.count(g)) return FlagError(flag, absl::StrCat("names '", g, "' twice"));
    return absl::OkStatus();
  };
  for (const std::string& g : absl::GetFlag(FLAGS_freeze)) {
    if (absl::Status s = check_group("freeze", g); !s.ok()) return s;
    o.lr_scale[g] = 0;
  }
  for (const std::string& item : absl::GetFlag(FLAGS_lr_scale)) {
    std::pair<std::string, std::string> kv = absl::StrSplit(item, absl::MaxSplits('=', 1));
    double factor = 0;
    if (!absl::SimpleAtod(kv.second, &factor) || !std::isfinite(factor) || factor <= 0 ||
        factor > 1e6) {
      return FlagError("lr_scale", absl::StrCat("wants GROUP=FACTOR with FACTOR in (0, 1e6], got '",
                                                item, "' (freeze a group with --freeze)"));
    }
    if (absl::Status s = check_group("lr_scale", kv.first); !s.ok()) {
      return o.lr_scale.count(kv.first)
                 ? FlagError("lr_scale", absl::StrCat("'", kv.first,
                                                      "' is also frozen or listed "
                                                      "twice"))
                 : s;
    }
    o.lr_scale[kv.first] = factor;
  }
  return o;
}

absl::StatusOr<std::map<std::string, std::string>> LoadInitFromFlags(TrainOptions* options) {
  const std::string path = absl::GetFlag(FLAGS_init);
  if (path.empty()) return std::map<std::string, std::string>{};
  absl::StatusOr<ModelParamsFile> init = LoadModelParamsFile(path);
  if (!init.ok())
    return absl::Status(init.status().code(), absl::StrCat("--init: ", init.status().message()));
  if (init->params.arch != options->arch) {
    return absl::InvalidArgumentError(
        absl::StrCat("--init: '", path, "' holds ", ArchitectureName(init->params.arch),
                     " weights, the architecture trained is ", ArchitectureName(options->arch)));
  }
  if (init->params.base != options->output_base) {
    return absl::InvalidArgumentError(absl::StrCat(
        "--init: '", path, "' has outputs relative to ", OutputBaseName(init->params.base),
        ", the run's --output_base is ", OutputBaseName(options->output_base)));
  }
  // What the new weights say of their start: enough to find the pre-training's own record,
  // and, through its init_sha256, the chain of starts before it.
  nlohmann::json summary = {{"path", RecordedPath(path)}, {"sha256", init->version}};
  for (const char* key :
       {"architecture", "dataset", "dataset_sha256", "recipe", "epochs_run", "weights_epoch",
        "trainer_commit", "init_sha256", "frozen", "lr_scale", "mix"}) {
    if (auto it = init->metadata.find(key); it != init->metadata.end()) summary[key] = it->second;
  }
  options->init = std::move(init->params);
  options->init_sha256 = init->version;
  return std::map<std::string, std::string>{{"init", summary.dump()},
                                            {"init_sha256", options->init_sha256},
                                            {"optimizer_state", "fresh (Adam moments from zero)"}};
}

std::vector<std::string> TrainingFlagNames() {
  return {"recipe",     "epochs",         "batch",        "lr",         "seed",
          "validation", "early_stopping", "weight_decay", "mirror",     "neighbour_noise",
          "init",       "freeze",         "lr_scale",     "output_base"};
}

std::map<std::string, std::string> RecipeMetadata(const TrainOptions& o) {
  std::map<std::string, std::string> m = {
      {"recipe", o.recipe},
      {"epochs", absl::StrCat(o.epochs)},
      {"batch", absl::StrCat(o.batch)},
      {"lr", ExactDecimal(o.lr)},
      {"seed", absl::StrCat(o.seed)},
      {"validation_fraction", ExactDecimal(o.validation_fraction)},
      {"early_stopping", absl::StrCat(o.early_stopping)},
      {"optimizer", o.weight_decay > 0 ? "AdamW" : "Adam"},
      {"weight_decay", ExactDecimal(o.weight_decay)},
      {"mirror", o.mirror ? "true" : "false"},
      {"neighbour_noise_ft", ExactDecimal(o.neighbour_noise_ft)}};
  std::vector<std::string> frozen, scaled;
  for (const auto& [group, factor] : o.lr_scale) {
    if (factor == 0) {
      frozen.push_back(group);
    } else {
      scaled.push_back(absl::StrCat(group, "=", ExactDecimal(factor)));
    }
  }
  if (o.output_base != OutputBase::kOrigin)
    m["output_base"] = std::string(OutputBaseName(o.output_base));
  if (!frozen.empty()) m["frozen"] = absl::StrJoin(frozen, ",");
  if (!scaled.empty()) m["lr_scale"] = absl::StrJoin(scaled, ",");
  return m;
}

}  // namespace trajpred
