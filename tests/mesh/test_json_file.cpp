// JSON files: errors name the file and the line where parsing stopped, in our words.
#include <gtest/gtest.h>

#include "mesh/errors.h"
#include "mesh/json_file.h"
#include "test_util.h"

namespace lcol::test {
namespace {

TEST(JsonFile, ParsesAndNamesTheLineOfAnError) {
  const std::string dir = temp_dir();
  const std::string ok = write_file(dir + "/ok.json", "{\n  \"a\": [1, 2],\n  \"b\": \"x\"\n}\n");
  const nlohmann::json j = read_json_file(ok);
  EXPECT_EQ(j.at("a").size(), 2u);
  EXPECT_EQ(j.at("b"), "x");
  struct Case {
    std::string text;
    std::int64_t line;
  } cases[] = {
      {"{\n  \"a\": 1,\n  oops\n}\n", 3},  // a bare word on line 3
      {"{\"a\": 1", 1},                     // truncated: ends on line 1
      {"{\n\"a\": 1,\n", 3},                // truncated after a newline: the end is line 3
      {"", 1},                              // empty
  };
  for (const Case& c : cases) {
    const std::string path = write_file(dir + "/bad.json", c.text);
    try {
      read_json_file(path);
      ADD_FAILURE() << "no error for " << c.text;
    } catch (const ParseError& e) {
      EXPECT_EQ(e.file(), path);
      EXPECT_EQ(e.line(), c.line) << c.text;
      EXPECT_NE(std::string(e.what()).find("malformed JSON: "), std::string::npos) << e.what();
      EXPECT_EQ(std::string(e.what()).find("[json.exception"), std::string::npos) << e.what();
    }
  }
  EXPECT_THROW(read_json_file(dir + "/missing.json"), IoError);
  EXPECT_THROW(parse_json_text("[1,", "mem.json"), ParseError);
}

}  // namespace
}  // namespace lcol::test
