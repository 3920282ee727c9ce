// Bf16Autocast: bf16 autocast on CUDA for a scope, when asked for and the
// device is CUDA (the training step, prediction, benchmarks). The previous
// autocast state comes back at the end of the scope, also on exceptions;
// the outermost scope clears autocast's cast cache.
//
// Bf16CastCacheScope: keeps that cast cache alive over a pass of forwards
// with frozen weights (evaluation, pseudo-labelling, `toda detect`), so that
// each weight is cast to bf16 once per pass instead of once per forward. At
// batch 1 the per-forward casts cost more than bf16 saves. It enables no
// autocast itself; only the Bf16Autocast scopes inside it do. Never hold one
// across an optimizer step: the cached copies would be of the old weights.
#pragma once

#include <ATen/autocast_mode.h>
#include <c10/core/Device.h>

namespace toda::model {

class Bf16Autocast {
 public:
  Bf16Autocast(bool enable, const c10::Device& device) : active_(enable && device.is_cuda()) {
    if (!active_) return;
    was_enabled_ = at::autocast::is_autocast_enabled(at::kCUDA);
    was_dtype_ = at::autocast::get_autocast_dtype(at::kCUDA);
    at::autocast::set_autocast_enabled(at::kCUDA, true);
    at::autocast::set_autocast_dtype(at::kCUDA, at::kBFloat16);
    at::autocast::increment_nesting();
  }
  ~Bf16Autocast() {
    if (!active_) return;
    if (at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
    at::autocast::set_autocast_enabled(at::kCUDA, was_enabled_);
    at::autocast::set_autocast_dtype(at::kCUDA, was_dtype_);
  }
  Bf16Autocast(const Bf16Autocast&) = delete;
  Bf16Autocast& operator=(const Bf16Autocast&) = delete;

 private:
  bool active_;
  bool was_enabled_ = false;
  at::ScalarType was_dtype_ = at::kBFloat16;
};

class Bf16CastCacheScope {
 public:
  Bf16CastCacheScope(bool enable, const c10::Device& device) : active_(enable && device.is_cuda()) {
    if (active_) at::autocast::increment_nesting();
  }
  ~Bf16CastCacheScope() {
    if (active_ && at::autocast::decrement_nesting() == 0) at::autocast::clear_cache();
  }
  Bf16CastCacheScope(const Bf16CastCacheScope&) = delete;
  Bf16CastCacheScope& operator=(const Bf16CastCacheScope&) = delete;

 private:
  bool active_;
};

}  // namespace toda::model
