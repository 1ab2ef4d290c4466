#include <gtest/gtest.h>

#include "usard/daemon/status_protocol.hpp"

namespace usard::daemon {
namespace {

TEST(StatusProtocol, ParsesARequest) {
  auto r = parseStatusRequest(R"({"cmd":"status","id":7})");
  ASSERT_TRUE(r.has_value());
  EXPECT_EQ(r->cmd, "status");
  EXPECT_EQ(r->id, 7);
  EXPECT_TRUE(r->args.is_object());
}

TEST(StatusProtocol, ToleratesCarriageReturn) {
  EXPECT_TRUE(parseStatusRequest("{\"cmd\":\"pose\"}\r").has_value());
}

TEST(StatusProtocol, RejectsMalformedInput) {
  const std::pair<const char*, const char*> cases[] = {
      {"", "bad_request"},
      {"{", "bad_json"},
      {"not json", "bad_json"},
      {"[1,2]", "bad_request"},
      {"\"status\"", "bad_request"},
      {R"({"id":1})", "bad_request"},
      {R"({"cmd":5})", "bad_request"},
      {R"({"cmd":"status","args":[]})", "bad_request"},
      {R"({"cmd":"status","extra":true})", "bad_request"},
      {"{\"cmd\":\"\xff\xfe\"}", "bad_json"},
  };
  for (const auto& [line, code] : cases) {
    auto r = parseStatusRequest(line);
    ASSERT_FALSE(r.has_value()) << line;
    EXPECT_EQ(r.error().code, code) << line;
    EXPECT_FALSE(r.error().message.empty());
  }
}

TEST(StatusProtocol, KeepsTheIdOfABadRequest) {
  auto r = parseStatusRequest(R"({"id":"abc"})");
  ASSERT_FALSE(r.has_value());
  EXPECT_EQ(r.error().id, "abc");
  const auto reply = nlohmann::json::parse(errorReply(r.error()));
  EXPECT_EQ(reply["id"], "abc");
  EXPECT_EQ(reply["ok"], false);
  EXPECT_EQ(reply["error"]["code"], "bad_request");
}

TEST(StatusProtocol, RefusesAKeyGivenTwiceAtAnyDepth) {
  // The last "cmd" won before: this line shut the daemon down.
  for (const char* line :
       {R"({"cmd":"status","cmd":"shutdown"})", R"({"id":1,"cmd":"save","id":2})",
        R"({"cmd":"save","args":{"what":"map","what":"all"}})", R"({"cmd":"save","args":{"list":[{"a":1,"a":2}]}})"}) {
    auto r = parseStatusRequest(line);
    ASSERT_FALSE(r.has_value()) << line;
    EXPECT_EQ(r.error().code, "bad_request") << line;
    EXPECT_NE(r.error().message.find("duplicate key"), std::string::npos) << r.error().message;
  }
  // The same key in sibling objects is no duplicate.
  EXPECT_TRUE(parseStatusRequest(R"({"cmd":"save","args":{"list":[{"a":1},{"a":2}],"a":3}})").has_value());
  auto named = parseStatusRequest(R"({"cmd":"status","cmd":"shutdown"})");
  ASSERT_FALSE(named.has_value());
  EXPECT_NE(named.error().message.find("\"cmd\""), std::string::npos);
}

TEST(StatusProtocol, RepliesAreSingleLines) {
  const std::string ok = okReply(1, {{"text", "two\nlines"}});
  EXPECT_EQ(ok.find('\n'), std::string::npos);
  EXPECT_EQ(nlohmann::json::parse(ok)["result"]["text"], "two\nlines");
}

}  // namespace
}  // namespace usard::daemon
