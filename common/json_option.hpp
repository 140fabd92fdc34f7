#pragma once
// Options structs to and from JSON from one field list per struct: each key with its member, its
// type and its valid range, written once and used for reading, writing and IsValid. Reading is
// strict, where nlohmann's own conversions (and NLOHMANN_DEFINE_TYPE_*) are lax: true does not
// become 1, 2.5 does not become 2, 1e12 is not narrowed into an int, and unknown keys are errors.
// Every message names the value's full path and what was wrong, with the value as written:
//   session.sampler.num_samples must be an integer in [1, 10000000], got 1e12
//   session: unknown key "num_querys", did you mean "num_queries"? (valid keys: domain, ...)

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdint>
#include <functional>
#include <initializer_list>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <utility>
#include <vector>

namespace dempref {

// The deepest nesting of arrays and objects in JSON text (strings and their escapes skipped), read
// before a request body is parsed: input nested past any use is refused before something recursive
// walks it (nlohmann's dump() recurses; under AddressSanitizer 60,000 levels overflow the stack).
inline int JsonNestingDepth(std::string_view text);

// How deep a request body may nest (an answer or a demonstration edit nests 3 levels at most).
inline constexpr int kMaxBodyNesting = 32;

inline int JsonNestingDepth(std::string_view text) {
  int depth = 0;
  int deepest = 0;
  bool in_string = false;
  bool escaped = false;
  for (const char c : text) {
    if (in_string) {
      if (escaped) {
        escaped = false;
      } else if (c == '\\') {
        escaped = true;
      } else if (c == '"') {
        in_string = false;
      }
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      deepest = std::max(deepest, ++depth);
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return deepest;
}

// `parent.key` and `parent[index]`: where a value sits in a document, for messages.
inline std::string JsonPath(const std::string& parent, const std::string& key) {
  return parent.empty() ? key : parent + "." + key;
}
inline std::string JsonPath(const std::string& parent, std::size_t index) {
  return parent + "[" + std::to_string(index) + "]";
}

// The shortest text that reads back as x, the way people write numbers: 1e12, 2.5, 3, 1e-5.
inline std::string ShortestNumber(double x) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof buf, x);
  std::string s(buf, result.ptr);
  const auto e = s.find('e');
  if (e != std::string::npos) {  // to_chars writes 1e+12 and 1e-05
    std::size_t i = e + 1;
    const bool negative = s[i] == '-';
    if (s[i] == '-' || s[i] == '+') ++i;
    while (i + 1 < s.size() && s[i] == '0') ++i;
    s = s.substr(0, e + 1) + (negative ? "-" : "") + s.substr(i);
  }
  return s;
}

// A value as the user wrote it, for messages: integers exactly (never narrowed), floats in their
// shortest form, strings quoted and escaped, long values clipped.
inline std::string JsonWritten(const nlohmann::json& value) {
  if (value.is_number_float()) {
    const std::string s = ShortestNumber(value.get<double>());
    // A float that holds an integer still reads as a float (true and 1.0 are not 1).
    return s.find_first_of(".en") == std::string::npos ? s + ".0" : s;
  }
  std::string text = value.dump(-1, ' ', true, nlohmann::json::error_handler_t::replace);
  if (text.size() > 60) text = text.substr(0, 57) + "...";
  return text;
}

// Throws std::invalid_argument "path must be a JSON object, got ..." unless `json` is one.
inline const nlohmann::json& ExpectJsonObject(const nlohmann::json& json, const std::string& path) {
  if (!json.is_object()) {
    throw std::invalid_argument(path + " must be a JSON object, got " + JsonWritten(json));
  }
  return json;
}

namespace json_detail {

inline std::size_t EditDistance(const std::string& a, const std::string& b) {
  std::vector<std::size_t> row(b.size() + 1);
  for (std::size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (std::size_t i = 1; i <= a.size(); ++i) {
    std::size_t diagonal = row[0];
    row[0] = i;
    for (std::size_t j = 1; j <= b.size(); ++j) {
      const std::size_t substitute = diagonal + (a[i - 1] == b[j - 1] ? 0 : 1);
      diagonal = row[j];
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, substitute});
    }
  }
  return row[b.size()];
}

// a <= b for any two integer types, without the signed/unsigned conversion traps.
template <class A, class B>
constexpr bool IntLessEqual(A a, B b) {
  if constexpr (std::is_signed_v<A> == std::is_signed_v<B>) {
    return a <= b;
  } else if constexpr (std::is_signed_v<A>) {
    return a < 0 || static_cast<std::make_unsigned_t<A>>(a) <= b;
  } else {
    return b >= 0 && a <= static_cast<std::make_unsigned_t<B>>(b);
  }
}

template <class Int, class V>
std::optional<Int> Narrow(V v, Int lo, Int hi) {
  if (IntLessEqual(lo, v) && IntLessEqual(v, hi)) return static_cast<Int>(v);
  return std::nullopt;
}

// "a", "b", "c" (quoted, for messages).
inline std::string QuotedList(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "\"" : ", \"") + n + "\"";
  return s;
}

template <class Int>
std::string IntegerRangeText(Int lo, Int hi) {
  return "an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
}

}  // namespace json_detail

// The one unknown-key check every JSON reader uses: throws std::invalid_argument
// `path: unknown key "k", did you mean "key"? (valid keys: a, b, c)` for the first key of `object`
// that `valid` does not hold.
inline void CheckKnownKeys(const nlohmann::json& object, const std::string& path,
                           const std::vector<std::string>& valid) {
  for (const auto& item : object.items()) {
    const std::string& key = item.key();
    bool known = false;
    for (const auto& v : valid) known = known || v == key;
    if (known) continue;
    std::string list, nearest;
    std::size_t best = 3;  // suggest only a near miss (at most two edits)
    for (const auto& v : valid) {
      list += (list.empty() ? "" : ", ") + v;
      if (key.size() > 64) continue;  // no typo; and a hostile key costs no quadratic work
      const std::size_t d = json_detail::EditDistance(key, v);
      if (d < best && d < v.size()) {
        best = d;
        nearest = v;
      }
    }
    throw std::invalid_argument(path + ": unknown key " + JsonWritten(key) +
                                (nearest.empty() ? "" : ", did you mean \"" + nearest + "\"?") +
                                " (valid keys: " + list + ")");
  }
}

// A range of real numbers; JSON itself holds finite numbers only.
struct Interval {
  double lo = -std::numeric_limits<double>::infinity();
  double hi = std::numeric_limits<double>::infinity();
  bool lo_open = true;
  bool hi_open = true;  // false with hi = inf: infinity is allowed (in code; JSON cannot say it)

  static Interval Any() { return {}; }
  static Interval AtLeast(double lo) {
    return {lo, std::numeric_limits<double>::infinity(), false, true};
  }
  static Interval Above(double lo) {
    return {lo, std::numeric_limits<double>::infinity(), true, true};
  }
  static Interval Closed(double lo, double hi) { return {lo, hi, false, false}; }
  static Interval AboveUpTo(double lo, double hi) { return {lo, hi, true, false}; }
  Interval OrInfinite() const { return {lo, hi, lo_open, false}; }

  bool Contains(double x) const {
    return (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);  // false for NaN
  }
  // "a number > 0", "a number in (0, 0.5]".
  std::string Text() const {
    const bool low = std::isfinite(lo), high = std::isfinite(hi);
    if (!low && !high) return "a finite number";
    if (!high) return std::string("a number ") + (lo_open ? "> " : ">= ") + ShortestNumber(lo);
    if (!low) return std::string("a number ") + (hi_open ? "< " : "<= ") + ShortestNumber(hi);
    return std::string("a number in ") + (lo_open ? "(" : "[") + ShortestNumber(lo) + ", " +
           ShortestNumber(hi) + (hi_open ? ")" : "]");
  }
};

// Strict readers of one value at `path`, for the field lists below and for readers of documents
// that are not options structs. An integer may be written 1000, 1e3 or 1000.0 (JSON Schema's
// rule: a number with no fractional part); the range is checked before the value is narrowed.
template <class Int>
Int ReadJsonInteger(const nlohmann::json& value, const std::string& path, Int lo, Int hi) {
  static_assert(std::is_integral_v<Int> && !std::is_same_v<Int, bool>, "an integer type");
  using json_detail::Narrow;
  std::optional<Int> got;
  if (value.is_number_unsigned()) {
    got = Narrow(value.get<std::uint64_t>(), lo, hi);
  } else if (value.is_number_integer()) {
    got = Narrow(value.get<std::int64_t>(), lo, hi);
  } else if (value.is_number_float()) {
    const double d = value.get<double>();
    if (std::isfinite(d) && std::trunc(d) == d) {
      if (d >= -0x1p63 && d < 0x1p63) {
        got = Narrow(static_cast<std::int64_t>(d), lo, hi);
      } else if (d >= 0.0 && d < 0x1p64) {
        got = Narrow(static_cast<std::uint64_t>(d), lo, hi);
      }
    }
  }
  if (!got) {
    throw std::invalid_argument(path + " must be " + json_detail::IntegerRangeText(lo, hi) +
                                ", got " + JsonWritten(value));
  }
  return *got;
}

inline double ReadJsonNumber(const nlohmann::json& value, const std::string& path,
                             const Interval& range = Interval::Any()) {
  if (!value.is_number() || !range.Contains(value.get<double>())) {
    throw std::invalid_argument(path + " must be " + range.Text() + ", got " + JsonWritten(value));
  }
  return value.get<double>();
}

inline bool ReadJsonFlag(const nlohmann::json& value, const std::string& path) {
  if (!value.is_boolean()) {
    throw std::invalid_argument(path + " must be true or false, got " + JsonWritten(value));
  }
  return value.get<bool>();
}

// `allowed` empty: any string.
inline std::string ReadJsonText(const nlohmann::json& value, const std::string& path,
                                const std::vector<std::string>& allowed = {}) {
  bool ok = value.is_string() && allowed.empty();
  for (const auto& a : allowed) ok = ok || (value.is_string() && value.get<std::string>() == a);
  if (!ok) {
    throw std::invalid_argument(
        path + " must be " +
        (allowed.empty() ? "a string" : "one of " + json_detail::QuotedList(allowed)) + ", got " +
        JsonWritten(value));
  }
  return value.get<std::string>();
}

// One of `names`, written as its text.
template <class E>
E ReadJsonChoice(const nlohmann::json& value, const std::string& path,
                 const std::vector<std::pair<std::string, E>>& names) {
  std::vector<std::string> texts;
  for (const auto& n : names) texts.push_back(n.first);
  const std::string text = ReadJsonText(value, path, texts);
  for (const auto& n : names) {
    if (n.first == text) return n.second;
  }
  return names.front().second;  // not reached: ReadJsonText accepted one of the names
}

// (ToString(value), value) for each value: the names of an enum whose ToString gives its JSON text.
template <class E>
std::vector<std::pair<std::string, E>> NamesByToString(std::initializer_list<E> values) {
  std::vector<std::pair<std::string, E>> names;
  for (E value : values) names.emplace_back(ToString(value), value);
  return names;
}

// The field list of an options struct T: declared once, chained, one line per key, e.g.
//   JsonFields<SamplerOptions>("sampler")
//       .Integer("num_samples", &SamplerOptions::num_samples, 1, 10000000)
//       .Integer("burn_in", &SamplerOptions::burn_in, 0, 10000000);
// `access` is a member pointer, or a generic lambda for a member further down:
//   [](auto& o) -> auto& { return o.demonstrations.num_starts; }
template <class T>
class JsonFields {
 public:
  template <class Access>
  using Member = std::decay_t<std::invoke_result_t<Access&, T&>>;
  // read(value, path, out) checks and stores one value; write gives its JSON (null: key left out);
  // check (may be empty) gives "" or what is wrong with a value set in code.
  using Reader = std::function<void(const nlohmann::json&, const std::string&, T*)>;
  using Writer = std::function<nlohmann::json(const T&)>;
  using Checker = std::function<std::string(const T&)>;

  // `owner` is the root of the paths in messages when FromJson is given none ("session").
  explicit JsonFields(std::string owner) : owner_(std::move(owner)) {}
  const std::string& owner() const { return owner_; }

  template <class Access>
  JsonFields& Integer(std::string key, Access access,
                      Member<Access> lo = std::numeric_limits<Member<Access>>::lowest(),
                      Member<Access> hi = std::numeric_limits<Member<Access>>::max()) {
    using M = Member<Access>;
    return Custom(
        key,
        [access, lo, hi](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ReadJsonInteger<M>(v, path, lo, hi);
        },
        [access](const T& t) { return nlohmann::json(std::invoke(access, t)); },
        [access, lo, hi, key](const T& t) -> std::string {
          const M x = std::invoke(access, t);
          if (lo <= x && x <= hi) return "";
          return key + " must be " + json_detail::IntegerRangeText(lo, hi) + ", got " +
                 std::to_string(x);
        });
  }

  // A value that is not finite (say an infinite deadline) is left out of ToJson.
  template <class Access>
  JsonFields& Number(std::string key, Access access, Interval range = Interval::Any()) {
    return Custom(
        key,
        [access, range](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ReadJsonNumber(v, path, range);
        },
        [access](const T& t) {
          const double x = std::invoke(access, t);
          return std::isfinite(x) ? nlohmann::json(x) : nlohmann::json();
        },
        [access, range, key](const T& t) -> std::string {
          const double x = std::invoke(access, t);
          return range.Contains(x)
                     ? ""
                     : key + " must be " + range.Text() + ", got " + ShortestNumber(x);
        });
  }

  template <class Access>
  JsonFields& Flag(std::string key, Access access) {
    return Custom(
        key,
        [access](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ReadJsonFlag(v, path);
        },
        [access](const T& t) { return nlohmann::json(static_cast<bool>(std::invoke(access, t))); });
  }

  // A string; `allowed` empty: any.
  template <class Access>
  JsonFields& Text(std::string key, Access access, std::vector<std::string> allowed = {}) {
    return Custom(
        key,
        [access, allowed](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ReadJsonText(v, path, allowed);
        },
        [access](const T& t) { return nlohmann::json(std::invoke(access, t)); },
        [access, allowed, key](const T& t) -> std::string {
          if (allowed.empty()) return "";
          for (const auto& a : allowed) {
            if (a == std::invoke(access, t)) return "";
          }
          return key + " must be one of " + json_detail::QuotedList(allowed) + ", got " +
                 JsonWritten(std::invoke(access, t));
        });
  }

  // An enum written as one of `names`.
  template <class Access>
  JsonFields& Choice(std::string key, Access access,
                     std::vector<std::pair<std::string, Member<Access>>> names) {
    std::vector<std::string> texts;
    for (const auto& n : names) texts.push_back(n.first);
    return Custom(
        key,
        [access, names](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ReadJsonChoice(v, path, names);
        },
        [access, names](const T& t) {
          for (const auto& n : names) {
            if (n.second == std::invoke(access, t)) return nlohmann::json(n.first);
          }
          return nlohmann::json();
        },
        [access, names, texts, key](const T& t) -> std::string {
          for (const auto& n : names) {
            if (n.second == std::invoke(access, t)) return "";
          }
          return key + " must be one of " + json_detail::QuotedList(texts);
        });
  }

  // A JSON object kept as it is; whoever uses it checks its contents.
  template <class Access>
  JsonFields& Object(std::string key, Access access) {
    return Custom(
        key,
        [access](const nlohmann::json& v, const std::string& path, T* out) {
          std::invoke(access, *out) = ExpectJsonObject(v, path);
        },
        [access](const T& t) { return nlohmann::json(std::invoke(access, t)); },
        [access, key](const T& t) -> std::string {
          return std::invoke(access, t).is_object() ? "" : key + " must be a JSON object";
        });
  }

  // A member that is itself an options struct with its own field list (missing keys keep the
  // member's values).
  template <class Access>
  JsonFields& Nested(std::string key, Access access, JsonFields<Member<Access>> fields) {
    return Custom(
        key,
        [access, fields](const nlohmann::json& v, const std::string& path, T* out) {
          fields.Read(v, path, &std::invoke(access, *out));
        },
        [access, fields](const T& t) { return fields.ToJson(std::invoke(access, t)); },
        [access, fields, key](const T& t) -> std::string {
          std::string why;
          return fields.Check(std::invoke(access, t), &why) ? "" : key + "." + why;
        });
  }

  JsonFields& Custom(std::string key, Reader read, Writer write, Checker check = {}) {
    fields_.push_back({std::move(key), std::move(read), std::move(write), std::move(check)});
    return *this;
  }

  // The same list without some keys (say, the ones a message carries in fields of its own).
  JsonFields Without(const std::vector<std::string>& keys) const {
    JsonFields copy(owner_);
    for (const auto& f : fields_) {
      bool drop = false;
      for (const auto& k : keys) drop = drop || k == f.key;
      if (!drop) copy.fields_.push_back(f);
    }
    return copy;
  }

  std::vector<std::string> Keys() const {
    std::vector<std::string> keys;
    for (const auto& f : fields_) keys.push_back(f.key);
    return keys;
  }

  nlohmann::json ToJson(const T& value) const {
    nlohmann::json json = nlohmann::json::object();
    for (const auto& f : fields_) {
      nlohmann::json v = f.write(value);
      if (!v.is_null()) json[f.key] = std::move(v);
    }
    return json;
  }

  // Reads the keys `json` has into `out`; the others keep out's values. null reads nothing.
  void Read(const nlohmann::json& json, const std::string& path, T* out) const {
    if (json.is_null()) return;
    CheckKnownKeys(ExpectJsonObject(json, path), path, Keys());
    for (const auto& f : fields_) {
      const auto it = json.find(f.key);
      if (it != json.end()) f.read(*it, JsonPath(path, f.key), out);
    }
  }

  // T's defaults with the keys of `json` read over them; `path` empty: owner().
  T FromJson(const nlohmann::json& json, const std::string& path = "") const {
    T value{};
    Read(json, path.empty() ? owner_ : path, &value);
    return value;
  }

  // Every field's range, on a value set in code; `why` (if not null) gets "key must be ...".
  bool Check(const T& value, std::string* why) const {
    for (const auto& f : fields_) {
      if (!f.check) continue;
      const std::string problem = f.check(value);
      if (problem.empty()) continue;
      if (why) *why = problem;
      return false;
    }
    return true;
  }

 private:
  struct Field {
    std::string key;
    Reader read;
    Writer write;
    Checker check;
  };

  std::string owner_;
  std::vector<Field> fields_;
};

}  // namespace dempref
