#include "train/training_flags.h"

#include <cmath>
#include <optional>

#include "absl/flags/flag.h"
#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "train/shared_flags.h"
#include "util/decimal.h"

ABSL_FLAG(std::string, recipe, "paper",
          "paper (the paper's protocol) or improved (early stopping on validation vehicles, "
          "AdamW, mirror, neighbour noise); the flags below override its values");
// The flags a recipe sets are optional: unset, they take the recipe's value.
ABSL_FLAG(std::optional<int32_t>, epochs, std::nullopt,
          "passes over the training pieces, 1 to 100000 (recipe paper: 20; improved: 30, at "
          "most)");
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
  if (o.epochs < 1 || o.epochs > 100000) {
    return FlagError("epochs", absl::StrCat("must be between 1 and 100000, got ", o.epochs));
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
  return o;
}

std::vector<std::string> TrainingFlagNames() {
  return {"recipe",     "epochs",         "batch",        "lr",     "seed",
          "validation", "early_stopping", "weight_decay", "mirror", "neighbour_noise"};
}

std::map<std::string, std::string> RecipeMetadata(const TrainOptions& o) {
  return {{"recipe", o.recipe},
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
}

}  // namespace trajpred
