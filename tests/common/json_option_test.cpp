// The strict JSON field lists: values are type- and range-checked before they are narrowed, unknown
// keys are named with the valid ones, every message carries the full path and the value as written.

#include "common/json_option.hpp"

#include <gtest/gtest.h>

#include <cstdint>
#include <functional>
#include <limits>
#include <string>

#include "../error_of.hpp"

namespace dempref {
namespace {

using nlohmann::json;

using testing::ErrorOf;

struct Inner {
  int count = 3;
};

enum class Colour { kRed, kBlue };

struct Outer {
  int size = 10;
  std::uint64_t seed = 7;
  double rate = 0.5;
  double deadline = std::numeric_limits<double>::infinity();
  bool verbose = false;
  std::string name = "a";
  std::string mode = "fast";
  Colour colour = Colour::kRed;
  json extra = json::object();
  Inner inner;
  int deep_count = 1;  // set through a lambda, as a flattened key
};

JsonFields<Inner> InnerFields() {
  return JsonFields<Inner>("inner").Integer("count", &Inner::count, 0, 5);
}

const JsonFields<Outer>& OuterFields() {
  static const JsonFields<Outer> fields =
      JsonFields<Outer>("outer")
          .Integer("size", &Outer::size, 1, 10000000)
          .Integer("seed", &Outer::seed)
          .Number("rate", &Outer::rate, Interval::AboveUpTo(0.0, 1.0))
          .Number("deadline", &Outer::deadline, Interval::Above(0.0).OrInfinite())
          .Flag("verbose", &Outer::verbose)
          .Text("name", &Outer::name)
          .Text("mode", &Outer::mode, {"fast", "slow"})
          .Choice("colour", &Outer::colour, {{"red", Colour::kRed}, {"blue", Colour::kBlue}})
          .Object("extra", &Outer::extra)
          .Nested("inner", &Outer::inner, InnerFields())
          .Integer(
              "deep_count", [](auto& o) -> auto& { return o.deep_count; }, 0, 9);
  return fields;
}

TEST(JsonOption, IntegersAreRangeCheckedBeforeTheyAreNarrowed) {
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", 1e12}});
            }),
            "outer.size must be an integer in [1, 10000000], got 1e12");
  // 2^32 + 1 would narrow to 1, a valid size.
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", 4294967297LL}});
            }),
            "outer.size must be an integer in [1, 10000000], got 4294967297");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", -4294967295LL}});
            }),
            "outer.size must be an integer in [1, 10000000], got -4294967295");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", 2.5}});
            }),
            "outer.size must be an integer in [1, 10000000], got 2.5");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", true}});
            }),
            "outer.size must be an integer in [1, 10000000], got true");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", "10"}});
            }),
            "outer.size must be an integer in [1, 10000000], got \"10\"");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"seed", -1}});
            }),
            "outer.seed must be an integer in [0, 18446744073709551615], got -1");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"seed", 1e20}});
            }),
            "outer.seed must be an integer in [0, 18446744073709551615], got 1e20");
}

TEST(JsonOption, AWholeNumberIsAnIntegerHoweverItIsWritten) {
  EXPECT_EQ(OuterFields().FromJson({{"size", 1e3}}).size, 1000);
  EXPECT_EQ(OuterFields().FromJson(json::parse(R"({"size": 1000.0})")).size, 1000);
  EXPECT_EQ(OuterFields().FromJson({{"seed", 18446744073709551615ULL}}).seed,
            18446744073709551615ULL);
  EXPECT_EQ(OuterFields().FromJson({{"seed", 0x1p63}}).seed, 9223372036854775808ULL);
}

TEST(JsonOption, OtherValuesAreCheckedByTypeAndRange) {
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"rate", 0}});
            }),
            "outer.rate must be a number in (0, 1], got 0");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"rate", 0.0}});
            }),
            "outer.rate must be a number in (0, 1], got 0.0");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"rate", "half"}});
            }),
            "outer.rate must be a number in (0, 1], got \"half\"");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"deadline", -1e-5}});
            }),
            "outer.deadline must be a number > 0, got -1e-5");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"verbose", 1}});
            }),
            "outer.verbose must be true or false, got 1");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"name", 3}});
            }),
            "outer.name must be a string, got 3");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"mode", "medium"}});
            }),
            "outer.mode must be one of \"fast\", \"slow\", got \"medium\"");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"colour", "green"}});
            }),
            "outer.colour must be one of \"red\", \"blue\", got \"green\"");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"extra", json::array({1, 2})}});
            }),
            "outer.extra must be a JSON object, got [1,2]");
  EXPECT_EQ(ErrorOf([] { OuterFields().FromJson(json::array()); }),
            "outer must be a JSON object, got []");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"deep_count", 10}});
            }),
            "outer.deep_count must be an integer in [0, 9], got 10");
}

TEST(JsonOption, NestedValuesCarryTheirWholePath) {
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"inner", {{"count", 6}}}}, "session.outer");
            }),
            "session.outer.inner.count must be an integer in [0, 5], got 6");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"inner", {{"cont", 1}}}});
            }),
            "outer.inner: unknown key \"cont\", did you mean \"count\"? (valid keys: count)");
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"inner", 4}});
            }),
            "outer.inner must be a JSON object, got 4");
}

TEST(JsonOption, UnknownKeysAreNamedWithTheValidKeys) {
  EXPECT_EQ(ErrorOf([] {
              OuterFields().FromJson({{"size", 2}, {"bogus", 1}});
            }),
            "outer: unknown key \"bogus\" (valid keys: size, seed, rate, deadline, verbose, name, "
            "mode, colour, "
            "extra, inner, deep_count)");
  EXPECT_EQ(
      ErrorOf([] {
        OuterFields().FromJson({{"sise", 2}});
      }).rfind("outer: unknown key \"sise\", did you mean \"size\"? (valid keys: size, seed", 0),
      0U);
  // A hostile key is quoted, escaped and clipped.
  const std::string message = ErrorOf([] {
    OuterFields().FromJson({{"\n\x01" + std::string(200, 'x'), 1}});
  });
  EXPECT_EQ(message.find('\n'), std::string::npos);
  EXPECT_EQ(message.find('\x01'), std::string::npos);
  EXPECT_LT(message.size(), 200U);
}

TEST(JsonOption, MissingKeysKeepTheirDefaultsAndToJsonReadsBack) {
  const Outer defaults = OuterFields().FromJson(json::object());
  EXPECT_EQ(defaults.size, 10);
  EXPECT_EQ(defaults.inner.count, 3);
  EXPECT_EQ(OuterFields().FromJson(nullptr).seed, 7U);
  const json written = OuterFields().ToJson(defaults);
  EXPECT_FALSE(
      written.contains("deadline"));  // JSON has no infinity: an infinite deadline is left out
  EXPECT_EQ(written.at("colour"), "red");
  EXPECT_EQ(written.at("inner"), json({{"count", 3}}));

  const json custom = {{"size", 5},           {"seed", 18446744073709551615ULL},
                       {"rate", 0.25},        {"deadline", 2.5},
                       {"verbose", true},     {"name", "b"},
                       {"mode", "slow"},      {"colour", "blue"},
                       {"extra", {{"k", 1}}}, {"inner", {{"count", 0}}},
                       {"deep_count", 9}};
  EXPECT_EQ(OuterFields().ToJson(OuterFields().FromJson(custom)), custom);
}

TEST(JsonOption, CheckReportsAValueSetInCodeByItsKey) {
  Outer o;
  std::string why;
  EXPECT_TRUE(OuterFields().Check(o, &why)) << why;
  o.inner.count = 9;
  EXPECT_FALSE(OuterFields().Check(o, &why));
  EXPECT_EQ(why, "inner.count must be an integer in [0, 5], got 9");
  o.inner.count = 1;
  o.rate = 2.0;
  EXPECT_FALSE(OuterFields().Check(o, nullptr));
  EXPECT_FALSE(OuterFields().Check(o, &why));
  EXPECT_EQ(why, "rate must be a number in (0, 1], got 2");
  o.rate = 1.0;
  o.mode = "medium";
  EXPECT_FALSE(OuterFields().Check(o, &why));
  EXPECT_EQ(why, "mode must be one of \"fast\", \"slow\", got \"medium\"");
}

TEST(JsonOption, WithoutDropsKeysFromReadingAndWriting) {
  const JsonFields<Outer> fewer = OuterFields().Without({"seed", "deadline"});
  EXPECT_EQ(fewer.Keys().size(), OuterFields().Keys().size() - 2);
  EXPECT_FALSE(fewer.ToJson(Outer{}).contains("seed"));
  EXPECT_NE(ErrorOf([&] {
              fewer.FromJson({{"seed", 1}});
            }).find("unknown key \"seed\""),
            std::string::npos);
}

TEST(JsonOption, NumbersAreWrittenTheWayPeopleWriteThem) {
  EXPECT_EQ(ShortestNumber(1e12), "1e12");
  EXPECT_EQ(ShortestNumber(1e-5), "1e-5");
  EXPECT_EQ(ShortestNumber(2.5), "2.5");
  EXPECT_EQ(ShortestNumber(0.3861), "0.3861");
  EXPECT_EQ(ShortestNumber(100.0), "100");
  EXPECT_EQ(JsonWritten(json(100.0)), "100.0");
  EXPECT_EQ(JsonWritten(json(-3)), "-3");
  EXPECT_EQ(JsonWritten(json(18446744073709551615ULL)), "18446744073709551615");
  EXPECT_EQ(JsonWritten(json(std::string(100, 'a'))).size(), 60U);
  EXPECT_EQ(Interval::AtLeast(0.0).Text(), "a number >= 0");
  EXPECT_EQ(Interval::Closed(0.0, 0.3861).Text(), "a number in [0, 0.3861]");
  EXPECT_EQ(Interval::Any().Text(), "a finite number");
}

TEST(JsonOption, NestingDepthSkipsStringsAndTheirEscapes) {
  EXPECT_EQ(JsonNestingDepth("42"), 0);
  EXPECT_EQ(JsonNestingDepth(R"({"answer": [2, 0, 1]})"), 2);
  EXPECT_EQ(JsonNestingDepth(R"({"a": "[[[{{{", "b": "\"[[", "c": [[{}]]})"), 4);
  EXPECT_EQ(JsonNestingDepth(std::string(60000, '[')), 60000);  // unclosed: still counted
}

}  // namespace
}  // namespace dempref
