#include "model/checkpoint.h"

#include <ATen/core/Dict.h>
#include <ATen/core/ivalue.h>
#include <c10/core/GradMode.h>
#include <spdlog/spdlog.h>
#include <caffe2/serialize/inline_container.h>
#include <torch/csrc/jit/serialization/pickle.h>
#include <torch/csrc/jit/serialization/pickler.h>
#include <torch/csrc/jit/serialization/pickler_helper.h>
#include <torch/nn/module.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iterator>
#include <map>
#include <set>
#include <string_view>
#include <vector>

#include "augment/data/dataset.h"
#include "augment/data/file_io.h"

namespace toda::model {

namespace {

using toda::data::DatasetError;
using Dict = c10::impl::GenericDict;

Dict new_dict() { return Dict(c10::StringType::get(), c10::AnyType::get()); }

constexpr const char* kFormat = "toda.checkpoint";
constexpr std::int64_t kVersion = 1;

// Every parameter and buffer of the module, by path name.
std::vector<std::pair<std::string, at::Tensor>> model_tensors(const torch::nn::Module& model) {
  std::vector<std::pair<std::string, at::Tensor>> out;
  for (const auto& item : model.named_parameters(/*recurse=*/true)) out.emplace_back(item.key(), item.value());
  for (const auto& item : model.named_buffers(/*recurse=*/true))
    if (item.value().defined()) out.emplace_back(item.key(), item.value());
  return out;
}

at::Tensor to_cpu_copy(const at::Tensor& t) { return t.detach().to(at::kCPU).contiguous(); }

// A generic list: a c10::List<double> would pickle as
// torch.jit._pickle.build_doublelist, which weights_only loading refuses.
c10::impl::GenericList moms_list(const OptimizerConfig& c) {
  c10::impl::GenericList l(c10::AnyType::get());
  l.push_back(c.moms[0]);
  l.push_back(c.moms[1]);
  return l;
}

// torch.save's zip layout (data.pkl, data/<key> per storage, byteorder) with
// plain pickled dicts and lists: torch::jit::pickle_save tags every container
// with torch.jit._pickle.restore_type_tag, a global that
// torch.load(weights_only=True) refuses.
std::vector<char> serialise(const c10::IValue& value) {
  std::vector<char> pickle_data;
  torch::jit::Pickler pickler([&](const char* bytes, std::size_t n) { pickle_data.insert(pickle_data.end(), bytes, bytes + n); },
                              /*tensor_table=*/nullptr, /*type_renamer=*/nullptr, /*memoized_class_types=*/nullptr,
                              /*get_tensor_id=*/nullptr, /*tag_aggregates=*/false);
  pickler.protocol();
  pickler.pushIValue(value);
  pickler.stop();
  std::vector<char> archive;
  caffe2::serialize::PyTorchStreamWriter writer([&](const void* data, std::size_t n) {
    const auto* bytes = static_cast<const char*>(data);
    archive.insert(archive.end(), bytes, bytes + n);
    return n;
  });
  writer.writeRecord("data.pkl", pickle_data.data(), pickle_data.size());
  static constexpr char kByteOrder[] = "little";
  writer.writeRecord("byteorder", kByteOrder, sizeof(kByteOrder) - 1);
  const std::vector<at::Tensor>& storages = pickler.tensorData();
  for (std::size_t i = 0; i < storages.size(); ++i) {
    const torch::jit::WriteableTensorData data = torch::jit::getWriteableTensorData(storages[i]);
    writer.writeRecord("data/" + std::to_string(i), data.data(), data.sizeInBytes());
  }
  writer.writeEndOfFile();
  return archive;
}

// Typed access to the unpickled dict, every failure naming the file and key.
class Reader {
 public:
  explicit Reader(std::string path) : path_(std::move(path)) {}

  [[noreturn]] void fail(const std::string& what) const {
    throw DatasetError("checkpoint " + path_ + ": " + what);
  }

  c10::impl::GenericDict dict(const c10::IValue& v, const std::string& key) const {
    if (!v.isGenericDict()) fail("'" + key + "' is not a dict");
    return v.toGenericDict();
  }
  c10::IValue at(const c10::impl::GenericDict& d, const std::string& key) const {
    const auto it = d.find(c10::IValue(key));
    if (it == d.end()) fail("missing '" + key + "'");
    return it->value();
  }
  bool has(const c10::impl::GenericDict& d, const std::string& key) const {
    return d.find(c10::IValue(key)) != d.end();
  }
  std::string string(const c10::impl::GenericDict& d, const std::string& key) const {
    const c10::IValue v = at(d, key);
    if (!v.isString()) fail("'" + key + "' is not a string");
    return v.toStringRef();
  }
  std::int64_t integer(const c10::impl::GenericDict& d, const std::string& key) const {
    const c10::IValue v = at(d, key);
    if (!v.isInt()) fail("'" + key + "' is not an integer");
    return v.toInt();
  }
  double real(const c10::impl::GenericDict& d, const std::string& key) const {
    const c10::IValue v = at(d, key);
    if (!v.isDouble()) fail("'" + key + "' is not a float");
    return v.toDouble();
  }
  at::Tensor tensor(const c10::impl::GenericDict& d, const std::string& key, const std::string& where) const {
    const c10::IValue v = at(d, key);
    if (!v.isTensor()) fail("'" + where + "' is not a tensor");
    return v.toTensor();
  }
  // name -> value of a dict keyed by strings.
  std::map<std::string, c10::IValue> entries(const c10::impl::GenericDict& d, const std::string& key) const {
    std::map<std::string, c10::IValue> out;
    for (const auto& e : d) {
      if (!e.key().isString()) fail("'" + key + "' has a key that is not a string");
      out.emplace(e.key().toStringRef(), e.value());
    }
    return out;
  }

 private:
  std::string path_;
};

struct Loaded {
  CheckpointInfo info;
  c10::impl::GenericDict root = new_dict();
};

Loaded read_file(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw DatasetError("checkpoint: cannot open " + path);
  std::vector<char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw DatasetError("checkpoint: cannot read " + path);
  const Reader r(path);
  c10::IValue value;
  try {
    value = torch::jit::pickle_load(bytes);
  } catch (const std::exception& e) {
    r.fail(std::string("not a readable torch pickle archive (") + e.what() + ")");
  }
  Loaded loaded;
  loaded.root = r.dict(value, "<root>");
  if (!r.has(loaded.root, "format") || r.string(loaded.root, "format") != kFormat)
    r.fail(std::string("not a toda checkpoint (no format '") + kFormat + "')");
  const std::int64_t version = r.integer(loaded.root, "version");
  if (version != kVersion) r.fail("version " + std::to_string(version) + " is not supported (expected 1)");
  loaded.info.config_name = r.string(loaded.root, "config_name");
  loaded.info.epoch = r.integer(loaded.root, "epoch");
  loaded.info.has_optimizer = r.has(loaded.root, "optimizer");
  if (loaded.info.has_optimizer) {
    const auto opt = r.dict(r.at(loaded.root, "optimizer"), "optimizer");
    loaded.info.schedule_step = r.integer(opt, "schedule_step");
  }
  return loaded;
}

void check_like(const Reader& r, const std::string& where, const at::Tensor& stored, const at::Tensor& target) {
  if (stored.sizes() != target.sizes())
    r.fail("'" + where + "' has shape " + std::string(c10::str(stored.sizes())) + ", the model expects " +
           std::string(c10::str(target.sizes())));
  if (stored.scalar_type() != target.scalar_type())
    r.fail("'" + where + "' has dtype " + std::string(c10::toString(stored.scalar_type())) + ", the model expects " +
           std::string(c10::toString(target.scalar_type())));
}

void warn_if_different(const std::string& path, const char* what, double saved, double now) {
  if (saved != now)
    spdlog::warn("checkpoint {}: saved with {} = {}, resuming with {}", path, what, saved, now);
}

}  // namespace

void save_checkpoint(const std::string& path, const torch::nn::Module& model, const OneCycleOptimizer* optimizer,
                     const CheckpointInfo& info) {
  Dict root = new_dict();
  root.insert("format", std::string(kFormat));
  root.insert("version", kVersion);
  root.insert("config_name", info.config_name);
  root.insert("epoch", info.epoch);
  Dict weights = new_dict();
  for (const auto& [name, tensor] : model_tensors(model)) weights.insert(name, to_cpu_copy(tensor));
  root.insert("model", weights);
  if (optimizer != nullptr) {
    const OptimizerConfig& c = optimizer->config();
    Dict opt = new_dict();
    opt.insert("schedule_step", optimizer->schedule_step());
    opt.insert("total_steps", optimizer->schedule().total_steps());
    opt.insert("lr", c.lr);
    opt.insert("weight_decay", c.weight_decay);
    opt.insert("div_factor", c.div_factor);
    opt.insert("final_div_factor", c.final_div_factor);
    opt.insert("pct_start", c.pct_start);
    opt.insert("moms", moms_list(c));
    Dict state = new_dict();
    for (std::size_t i = 0; i < optimizer->parameters().size(); ++i) {
      const AdamParamState& s = optimizer->states()[i];
      Dict entry = new_dict();
      entry.insert("exp_avg", to_cpu_copy(s.exp_avg));
      entry.insert("exp_avg_sq", to_cpu_copy(s.exp_avg_sq));
      entry.insert("step", s.step);
      state.insert(optimizer->parameters()[i].name, entry);
    }
    opt.insert("state", state);
    root.insert("optimizer", opt);
  }
  std::vector<char> bytes;
  try {
    bytes = serialise(c10::IValue(root));
  } catch (const std::exception& e) {
    throw DatasetError("checkpoint: cannot serialise " + path + ": " + e.what());
  }
  toda::data::write_file_atomically(path, std::string_view(bytes.data(), bytes.size()),
                                    toda::data::Durability::kSynced);
}

CheckpointInfo read_checkpoint_info(const std::string& path) { return read_file(path).info; }

CheckpointInfo load_checkpoint(const std::string& path, torch::nn::Module& model, OneCycleOptimizer* optimizer,
                               const std::string& expected_config_name) {
  Loaded loaded = read_file(path);
  const Reader r(path);
  if (!expected_config_name.empty() && loaded.info.config_name != expected_config_name)
    r.fail("written for config '" + loaded.info.config_name + "', not '" + expected_config_name + "'");

  // Model: the same names, shapes and dtypes, all checked before any copy.
  const auto stored = r.entries(r.dict(r.at(loaded.root, "model"), "model"), "model");
  const auto targets = model_tensors(model);
  std::vector<std::pair<at::Tensor, at::Tensor>> copies;  // destination, source
  std::set<std::string> expected;
  for (const auto& [name, target] : targets) {
    expected.insert(name);
    const auto it = stored.find(name);
    if (it == stored.end()) r.fail("has no entry for the model's '" + name + "'");
    if (!it->second.isTensor()) r.fail("'model." + name + "' is not a tensor");
    check_like(r, "model." + name, it->second.toTensor(), target);
    copies.emplace_back(target, it->second.toTensor());
  }
  for (const auto& [name, value] : stored)
    if (!expected.count(name)) r.fail("holds '" + name + "', which the model does not have");

  // Optimizer: one state per optimizer parameter, by name.
  std::vector<AdamParamState> states;
  std::int64_t schedule_step = 0;
  if (optimizer != nullptr) {
    if (!loaded.info.has_optimizer) r.fail("has no optimizer state to resume from");
    const auto opt = r.dict(r.at(loaded.root, "optimizer"), "optimizer");
    schedule_step = r.integer(opt, "schedule_step");
    if (schedule_step < 0) r.fail("negative schedule_step");
    const auto entries = r.entries(r.dict(r.at(opt, "state"), "optimizer.state"), "optimizer.state");
    std::set<std::string> names;
    for (const NamedParameter& p : optimizer->parameters()) {
      names.insert(p.name);
      const auto it = entries.find(p.name);
      if (it == entries.end()) r.fail("has no optimizer state for '" + p.name + "'");
      const std::string where = "optimizer.state." + p.name;
      const auto entry = r.dict(it->second, where);
      AdamParamState s;
      s.exp_avg = r.tensor(entry, "exp_avg", where + ".exp_avg");
      s.exp_avg_sq = r.tensor(entry, "exp_avg_sq", where + ".exp_avg_sq");
      s.step = r.integer(entry, "step");
      if (s.step < 0) r.fail("'" + where + ".step' is negative");
      check_like(r, where + ".exp_avg", s.exp_avg, p.tensor);
      check_like(r, where + ".exp_avg_sq", s.exp_avg_sq, p.tensor);
      states.push_back(std::move(s));
    }
    for (const auto& [name, value] : entries)
      if (!names.count(name)) r.fail("holds optimizer state for '" + name + "', which the optimizer does not have");
    const OptimizerConfig& c = optimizer->config();
    warn_if_different(path, "total_steps", double(r.integer(opt, "total_steps")),
                      double(optimizer->schedule().total_steps()));
    warn_if_different(path, "lr", r.real(opt, "lr"), c.lr);
    warn_if_different(path, "weight_decay", r.real(opt, "weight_decay"), c.weight_decay);
    warn_if_different(path, "div_factor", r.real(opt, "div_factor"), c.div_factor);
    warn_if_different(path, "final_div_factor", r.real(opt, "final_div_factor"), c.final_div_factor);
    warn_if_different(path, "pct_start", r.real(opt, "pct_start"), c.pct_start);
  }

  {
    const c10::NoGradGuard no_grad;
    for (auto& [destination, source] : copies) destination.copy_(source);
  }
  if (optimizer != nullptr) optimizer->restore(schedule_step, states);
  return loaded.info;
}

}  // namespace toda::model
