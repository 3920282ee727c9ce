#include "server/principals.h"

#include <openssl/crypto.h>
#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <stdexcept>

namespace toda::server {

namespace {

std::optional<Role> parse_role(const std::string& text) {
  if (text == "admin") return Role::kAdmin;
  if (text == "user") return Role::kUser;
  if (text == "worker") return Role::kWorker;
  return std::nullopt;
}

bool is_sha256_hex(const std::string& s) {
  return s.size() == 64 && std::all_of(s.begin(), s.end(), [](unsigned char c) {
           return std::isdigit(c) || (c >= 'a' && c <= 'f');
         });
}

}  // namespace

const char* role_name(Role role) {
  switch (role) {
    case Role::kAdmin: return "admin";
    case Role::kUser: return "user";
    case Role::kWorker: return "worker";
  }
  return "?";
}

PrincipalDirectory PrincipalDirectory::parse(const std::string& yaml_text, const std::string& where) {
  YAML::Node doc;
  try {
    doc = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(where + ": not YAML: " + e.what());
  }
  if (!doc.IsMap() || !doc["principals"] || !doc["principals"].IsSequence()) {
    throw std::runtime_error(where + ": needs a `principals:` list");
  }
  PrincipalDirectory directory;
  std::set<std::string> names, tokens, certificates;
  int index = 0;
  for (const auto& node : doc["principals"]) {
    const std::string at = where + ": principals[" + std::to_string(index++) + "]";
    if (!node.IsMap()) throw std::runtime_error(at + " is not a map");
    for (const auto& kv : node) {
      const std::string key = kv.first.Scalar();
      if (key != "name" && key != "roles" && key != "token_sha256" && key != "certificate") {
        throw std::runtime_error(at + "." + key + " is not a known key (name, roles, token_sha256, certificate)");
      }
    }
    Entry entry;
    entry.principal.name = node["name"] && node["name"].IsScalar() ? node["name"].Scalar() : "";
    if (entry.principal.name.empty()) throw std::runtime_error(at + ".name is missing");
    if (!names.insert(entry.principal.name).second) {
      throw std::runtime_error(at + ".name '" + entry.principal.name + "' appears twice");
    }
    if (!node["roles"] || !node["roles"].IsSequence() || node["roles"].size() == 0) {
      throw std::runtime_error(at + ".roles must list at least one of admin, user, worker");
    }
    for (const auto& r : node["roles"]) {
      const auto role = r.IsScalar() ? parse_role(r.Scalar()) : std::nullopt;
      if (!role) throw std::runtime_error(at + ".roles has '" + (r.IsScalar() ? r.Scalar() : "?") +
                                          "', not admin, user or worker");
      entry.principal.roles.insert(*role);
    }
    if (node["token_sha256"]) {
      entry.token_sha256 = node["token_sha256"].Scalar();
      std::transform(entry.token_sha256.begin(), entry.token_sha256.end(), entry.token_sha256.begin(),
                     [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
      if (!is_sha256_hex(entry.token_sha256)) {
        throw std::runtime_error(at + ".token_sha256 is not 64 hex digits (sha256sum of the token)");
      }
      if (!tokens.insert(entry.token_sha256).second) throw std::runtime_error(at + ".token_sha256 appears twice");
    }
    if (node["certificate"]) {
      entry.certificate = node["certificate"].Scalar();
      if (entry.certificate.empty()) throw std::runtime_error(at + ".certificate is empty");
      if (!certificates.insert(entry.certificate).second) {
        throw std::runtime_error(at + ".certificate '" + entry.certificate + "' appears twice");
      }
    }
    if (entry.token_sha256.empty() && entry.certificate.empty()) {
      throw std::runtime_error(at + " has neither token_sha256 nor certificate: nobody could be it");
    }
    directory.entries_.push_back(std::move(entry));
  }
  return directory;
}

PrincipalDirectory PrincipalDirectory::load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read the principals file '" + path + "'");
  std::ostringstream text;
  text << in.rdbuf();
  return parse(text.str(), path);
}

std::optional<Principal> PrincipalDirectory::by_token(const std::string& token) const {
  if (token.empty()) return std::nullopt;
  const std::string digest = sha256_hex(token);
  std::optional<Principal> found;
  for (const auto& e : entries_) {
    // Every entry is compared, in constant time, so timing tells nothing.
    if (e.token_sha256.size() == digest.size() &&
        CRYPTO_memcmp(e.token_sha256.data(), digest.data(), digest.size()) == 0) {
      found = e.principal;
    }
  }
  return found;
}

std::optional<Principal> PrincipalDirectory::by_certificate(const std::vector<std::string>& identities) const {
  for (const auto& identity : identities) {
    for (const auto& e : entries_) {
      if (!e.certificate.empty() && e.certificate == identity) return e.principal;
    }
  }
  return std::nullopt;
}

}  // namespace toda::server
