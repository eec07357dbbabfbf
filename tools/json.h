// A minimal JSON object writer for the CLI's --json output (keys in insertion order).
#pragma once

#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace surfelwave::cli {

class JsonObject {
 public:
  JsonObject& add(const std::string& key, const std::string& value) { return raw(key, quote(value)); }
  JsonObject& add(const std::string& key, const char* value) { return raw(key, quote(value)); }
  JsonObject& add(const std::string& key, double value) { return raw(key, number(value)); }
  JsonObject& add(const std::string& key, std::size_t value) { return raw(key, std::to_string(value)); }
  JsonObject& add(const std::string& key, int value) { return raw(key, std::to_string(value)); }
  JsonObject& add(const std::string& key, bool value) { return raw(key, value ? "true" : "false"); }
  JsonObject& add(const std::string& key, const std::vector<std::string>& values) {
    std::string s = "[";
    for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + quote(values[i]);
    return raw(key, s + "]");
  }
  JsonObject& add(const std::string& key, const std::vector<double>& values) {
    std::string s = "[";
    for (std::size_t i = 0; i < values.size(); ++i) s += (i ? ", " : "") + number(values[i]);
    return raw(key, s + "]");
  }
  JsonObject& add(const std::string& key, const JsonObject& object) { return raw(key, object.str()); }

  std::string str() const {
    std::string s = "{";
    for (std::size_t i = 0; i < fields_.size(); ++i) s += (i ? ", " : "") + fields_[i];
    return s + "}";
  }

  static std::string quote(const std::string& text) {
    std::string s = "\"";
    for (unsigned char c : text) {
      if (c == '"' || c == '\\') {
        s += '\\';
        s += static_cast<char>(c);
      } else if (c < 0x20) {
        char buf[8];
        std::snprintf(buf, sizeof buf, "\\u%04x", c);
        s += buf;
      } else {
        s += static_cast<char>(c);
      }
    }
    return s + "\"";
  }

  static std::string number(double value) {
    if (!std::isfinite(value)) return "null";
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.10g", value);
    return buf;
  }

 private:
  JsonObject& raw(const std::string& key, const std::string& value) {
    fields_.push_back(quote(key) + ": " + value);
    return *this;
  }
  std::vector<std::string> fields_;
};

}  // namespace surfelwave::cli
