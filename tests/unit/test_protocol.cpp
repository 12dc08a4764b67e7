// The protocol helpers every process shares: what a named source means, and back.
#include <gtest/gtest.h>

#include "ffsr/protocol.hpp"

namespace ffsr {
namespace {

TEST(Protocol, SourceNamesRoundTrip) {
  for (const std::string& who : {std::string("joint_pd"), kHoldSource, kZeroSource}) {
    const wire::ChannelSource src = channel_source("joints", who);
    EXPECT_EQ(src.channel, "joints");
    EXPECT_EQ(source_name(src), who);
  }
  EXPECT_EQ(channel_source("wheels", kHoldSource).kind, wire::SourceKind::Hold);
  EXPECT_EQ(channel_source("wheels", kZeroSource).kind, wire::SourceKind::Zero);
  const wire::ChannelSource ctl = channel_source("wheels", "attitude_pd");
  EXPECT_EQ(ctl.kind, wire::SourceKind::Controller);
  EXPECT_EQ(ctl.controller, "attitude_pd");
}

TEST(Protocol, SourcesOfFollowTheAssignment) {
  const wire::Assignment a = {{"joints", kHoldSource, {"joint_pd_b"}}, {"wheels", "attitude_pd", {}}};
  const std::vector<wire::ChannelSource> s = sources_of(a);
  ASSERT_EQ(s.size(), 2u);
  EXPECT_EQ(s[0], (wire::ChannelSource{"joints", wire::SourceKind::Hold, ""}));
  EXPECT_EQ(s[1], (wire::ChannelSource{"wheels", wire::SourceKind::Controller, "attitude_pd"}));
}

}  // namespace
}  // namespace ffsr
