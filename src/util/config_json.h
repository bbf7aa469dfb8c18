// Owns the one way every config struct is read from JSON: onto the struct's defaults. A key the
// struct lacks is an error naming it (a typo never trains with a default silently), a missing key
// keeps its documented default (so configs saved before a field existed still load), and a value
// of the wrong type is an error naming its key. Structs give nlohmann's NON_INTRUSIVE macro.
#pragma once
#include <string>

#include <nlohmann/json.hpp>

#include "util/error.h"
#include "util/files.h"

namespace posegen {

// A JSON file's contents; unreadable or malformed is an error naming `path`.
inline nlohmann::json read_json_file(const std::string& path) {
  try {
    return nlohmann::json::parse(read_file(path));
  } catch (const nlohmann::json::parse_error& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  } catch (const nlohmann::json::exception& e) {  // a number too large for a double (1e400), say
    fail(path, std::string("not usable JSON: ") + e.what());
  }
}

namespace config_detail {
// Integers fit integer or floating fields; otherwise the JSON types must agree.
inline bool same_kind(const nlohmann::json& field, const nlohmann::json& value) {
  if (field.is_number_float()) return value.is_number();
  if (field.is_number_unsigned()) return value.is_number_unsigned() || (value.is_number_integer() && value >= 0);
  if (field.is_number_integer()) return value.is_number_integer();
  if (field.is_array()) return value.is_array();
  return field.type() == value.type();
}
}  // namespace config_detail

// `section` names the config in messages ("model", "training"): "source: unknown model config key 'x'".
template <class Config>
Config read_config(const nlohmann::json& json, const std::string& source, const std::string& section) {
  if (!json.is_object()) fail(source, section + " config must be a JSON object");
  nlohmann::json merged = Config{};
  for (const auto& [key, value] : json.items()) {
    if (!merged.contains(key)) fail(source, "unknown " + section + " config key '" + key + "'");
    if (!config_detail::same_kind(merged[key], value))
      fail(source, section + " config key '" + key + "' must be like " + merged[key].dump() + ", got " + value.dump());
    merged[key] = value;
  }
  try {
    return merged.get<Config>();
  } catch (const nlohmann::json::exception& e) {  // an array of the wrong element type, say
    fail(source, "bad " + section + " config: " + e.what());
  }
}

}  // namespace posegen
