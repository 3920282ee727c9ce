// Training checkpoints: a model's parameters and buffers, the full optimizer
// state and where training stood, in one file that Python's torch.load reads.
//
// Guarantees:
//  - The file has torch.save's zip layout, holding one pickled dict of plain
//    containers (no TorchScript type tags):
//      format: "toda.checkpoint"   version: 1
//      config_name: str            epoch: int
//      model: {name: tensor}       every parameter and buffer, by module path
//                                  ("backbone.blocks.0.weight"), on the CPU
//      optimizer: {                absent when saved without an optimizer
//        schedule_step: int, total_steps: int, lr, weight_decay, div_factor,
//        final_div_factor, pct_start: float, moms: [float, float],
//        state: {name: {exp_avg: tensor, exp_avg_sq: tensor, step: int}}}
//    It loads in Python with torch.load(path, weights_only=True), and
//    ckpt["model"] fits torch's load_state_dict for a module of the same
//    names.
//  - Saving writes a temporary file beside the target, flushes it to disk and
//    renames it over the target: a crash leaves the old checkpoint or the new
//    one, never a torn file.
//  - Loading restores every bit: parameters, buffers, moments, step counts and
//    the schedule position, so that training continues exactly as if it had
//    not stopped. It checks everything before changing anything: a file that
//    is not a toda checkpoint, a missing or unexpected name, or a shape or
//    dtype mismatch throws toda::data::DatasetError naming the file and the
//    entry, and leaves the model and optimizer as they were.
#pragma once

#include <cstdint>
#include <string>

#include "model/one_cycle_optimizer.h"

namespace torch::nn {
class Module;
}

namespace toda::model {

struct CheckpointInfo {
  std::string config_name;         // the detector config the weights belong to
  std::int64_t epoch = 0;          // epochs completed
  std::int64_t schedule_step = 0;  // optimizer steps taken (read from the file; save takes the optimizer's)
  bool has_optimizer = false;      // read from the file
};

// Writes model (and optimizer, when not null) to path atomically. Throws
// toda::data::DatasetError when the file cannot be written.
void save_checkpoint(const std::string& path, const torch::nn::Module& model, const OneCycleOptimizer* optimizer,
                     const CheckpointInfo& info);

// Restores model (and optimizer, when not null) from path. A non-empty
// expected_config_name must equal the file's config name. The optimizer must
// hold the same named parameters as when saved; a different total step count
// or different hyperparameters are only logged (the schedule continues at the
// saved position under the optimizer's own settings).
CheckpointInfo load_checkpoint(const std::string& path, torch::nn::Module& model, OneCycleOptimizer* optimizer,
                               const std::string& expected_config_name = "");

// The file's metadata, without touching any model.
CheckpointInfo read_checkpoint_info(const std::string& path);

}  // namespace toda::model
