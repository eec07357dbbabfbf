// A minimal JSON object writer for the CLI's --json output (keys in insertion order), and a
// reader for the JSON files the CLI writes itself (the compress-dir manifest).
#pragma once

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <utility>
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
  JsonObject& add(const std::string& key, const std::vector<JsonObject>& objects) {
    std::string s = "[";
    for (std::size_t i = 0; i < objects.size(); ++i) s += (i ? ",\n  " : "\n  ") + objects[i].str();
    return raw(key, s + (objects.empty() ? "]" : "\n]"));
  }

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

struct JsonValue {
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };
  Type type = Type::kNull;
  bool boolean = false;
  double number = 0.0;
  std::string string;
  std::vector<JsonValue> items;                            // kArray
  std::vector<std::pair<std::string, JsonValue>> members;  // kObject, in file order

  // The member named `key` of an object; nullptr when absent or not an object.
  const JsonValue* find(const std::string& key) const {
    if (type != Type::kObject) return nullptr;
    for (const auto& [name, value] : members)
      if (name == key) return &value;
    return nullptr;
  }
  std::string stringOr(const std::string& key, const std::string& fallback) const {
    const JsonValue* v = find(key);
    return v && v->type == Type::kString ? v->string : fallback;
  }
  double numberOr(const std::string& key, double fallback) const {
    const JsonValue* v = find(key);
    return v && v->type == Type::kNumber ? v->number : fallback;
  }
};

// Parses one JSON text (RFC 8259; \u escapes outside the BMP are not combined). nullopt when
// the text is not JSON or nests deeper than 64 levels.
class JsonReader {
 public:
  static std::optional<JsonValue> parse(const std::string& text) {
    JsonReader reader(text);
    std::optional<JsonValue> value = reader.value(0);
    reader.skipSpace();
    if (!value || reader.at_ != text.size()) return std::nullopt;
    return value;
  }

 private:
  explicit JsonReader(const std::string& text) : text_(text) {}

  static constexpr int kMaxDepth = 64;

  void skipSpace() {
    while (at_ < text_.size() && (text_[at_] == ' ' || text_[at_] == '\n' || text_[at_] == '\r' || text_[at_] == '\t')) ++at_;
  }
  bool consume(char c) {
    skipSpace();
    if (at_ < text_.size() && text_[at_] == c) {
      ++at_;
      return true;
    }
    return false;
  }
  bool literal(const char* word) {
    const std::string w(word);
    if (text_.compare(at_, w.size(), w) != 0) return false;
    at_ += w.size();
    return true;
  }

  std::optional<JsonValue> value(int depth) {
    if (depth > kMaxDepth) return std::nullopt;
    skipSpace();
    if (at_ >= text_.size()) return std::nullopt;
    JsonValue v;
    const char c = text_[at_];
    if (c == '{') {
      ++at_;
      v.type = JsonValue::Type::kObject;
      if (consume('}')) return v;
      do {
        skipSpace();
        std::optional<std::string> key = stringToken();
        if (!key || !consume(':')) return std::nullopt;
        std::optional<JsonValue> member = value(depth + 1);
        if (!member) return std::nullopt;
        v.members.emplace_back(std::move(*key), std::move(*member));
      } while (consume(','));
      if (!consume('}')) return std::nullopt;
    } else if (c == '[') {
      ++at_;
      v.type = JsonValue::Type::kArray;
      if (consume(']')) return v;
      do {
        std::optional<JsonValue> item = value(depth + 1);
        if (!item) return std::nullopt;
        v.items.push_back(std::move(*item));
      } while (consume(','));
      if (!consume(']')) return std::nullopt;
    } else if (c == '"') {
      std::optional<std::string> s = stringToken();
      if (!s) return std::nullopt;
      v.type = JsonValue::Type::kString;
      v.string = std::move(*s);
    } else if (literal("true")) {
      v.type = JsonValue::Type::kBool;
      v.boolean = true;
    } else if (literal("false")) {
      v.type = JsonValue::Type::kBool;
    } else if (literal("null")) {
      v.type = JsonValue::Type::kNull;
    } else {
      const char* begin = text_.c_str() + at_;
      char* end = nullptr;
      v.number = std::strtod(begin, &end);
      if (end == begin || !std::isfinite(v.number)) return std::nullopt;
      v.type = JsonValue::Type::kNumber;
      at_ += static_cast<std::size_t>(end - begin);
    }
    return v;
  }

  std::optional<std::string> stringToken() {
    if (at_ >= text_.size() || text_[at_] != '"') return std::nullopt;
    ++at_;
    std::string s;
    while (at_ < text_.size() && text_[at_] != '"') {
      char c = text_[at_++];
      if (c != '\\') {
        s += c;
        continue;
      }
      if (at_ >= text_.size()) return std::nullopt;
      c = text_[at_++];
      switch (c) {
        case '"': case '\\': case '/': s += c; break;
        case 'b': s += '\b'; break;
        case 'f': s += '\f'; break;
        case 'n': s += '\n'; break;
        case 'r': s += '\r'; break;
        case 't': s += '\t'; break;
        case 'u': {
          if (at_ + 4 > text_.size()) return std::nullopt;
          char* end = nullptr;
          const std::string hex = text_.substr(at_, 4);
          const unsigned long code = std::strtoul(hex.c_str(), &end, 16);
          if (end != hex.c_str() + 4) return std::nullopt;
          at_ += 4;
          appendUtf8(s, code);
          break;
        }
        default: return std::nullopt;
      }
    }
    if (at_ >= text_.size()) return std::nullopt;
    ++at_;
    return s;
  }

  static void appendUtf8(std::string& s, unsigned long code) {
    if (code < 0x80) {
      s += static_cast<char>(code);
    } else if (code < 0x800) {
      s += static_cast<char>(0xC0 | (code >> 6));
      s += static_cast<char>(0x80 | (code & 0x3F));
    } else {
      s += static_cast<char>(0xE0 | (code >> 12));
      s += static_cast<char>(0x80 | ((code >> 6) & 0x3F));
      s += static_cast<char>(0x80 | (code & 0x3F));
    }
  }

  const std::string& text_;
  std::size_t at_ = 0;
};

}  // namespace surfelwave::cli
