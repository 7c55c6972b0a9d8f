// TLS, mTLS and the bearer token end to end, with certificates made by the openssl CLI for the
// test (a CA, a server certificate for localhost/127.0.0.1, a client certificate), and the token
// file's rotation without a restart.
#include <signal.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>
#include <thread>

#include "client/generated_scenes.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/server/server_process.h"

namespace trajpred::testing {
namespace {

namespace v1 = trajpred::v1;

std::string ReadAll(const std::string& path) {
  std::ifstream in(path);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class SecurityTest : public ::testing::Test {
 protected:
  void SetUp() override {
    if (std::system("openssl version > /dev/null 2>&1") != 0) GTEST_SKIP() << "no openssl CLI";
    dir_ = MakeTempDir("tls");
    WriteFile(dir_ + "/model.safetensors", ModelBytes(Architecture::kCnnLstm, 1));
    WriteFile(dir_ + "/san.ext", "subjectAltName=DNS:localhost,IP:127.0.0.1\n");
    const std::string d = dir_;
    const std::string script =
        "cd " + d +
        " && set -e && "
        "openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.pem -days 1 "
        "-subj /CN=trajpred-test-ca && "
        "openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr "
        "-subj /CN=localhost && "
        "openssl x509 -req -in server.csr -CA ca.pem -CAkey ca.key -CAcreateserial "
        "-out server.pem -days 1 -extfile san.ext && "
        "openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr "
        "-subj /CN=trajpred-client && "
        "openssl x509 -req -in client.csr -CA ca.pem -CAkey ca.key -CAcreateserial "
        "-out client.pem -days 1";
    ASSERT_EQ(std::system(("(" + script + ") > " + d + "/openssl.log 2>&1").c_str()), 0)
        << ReadAll(d + "/openssl.log");
  }

  // Predict through a channel; the status code.
  grpc::StatusCode Call(const std::string& target, std::shared_ptr<grpc::ChannelCredentials> creds,
                        const std::string& token = "") {
    auto stub = v1::TrajectoryPredictor::NewStub(grpc::CreateChannel(target, creds));
    std::mt19937_64 rng(1);
    v1::PredictRequest request;
    *request.mutable_scene() = client::GenerateScene(rng);
    v1::PredictResponse response;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    if (!token.empty()) ctx.AddMetadata("authorization", "Bearer " + token);
    return stub->Predict(&ctx, request, &response).error_code();
  }

  std::shared_ptr<grpc::ChannelCredentials> Tls(bool with_client_cert) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = ReadAll(dir_ + "/ca.pem");
    if (with_client_cert) {
      ssl.pem_cert_chain = ReadAll(dir_ + "/client.pem");
      ssl.pem_private_key = ReadAll(dir_ + "/client.key");
    }
    return grpc::SslCredentials(ssl);
  }

  // Waits (≤ 20 s) until the server's log holds `event` `count` times; true if it did.
  static bool AwaitLogged(const ServerProcess& server, const std::string& event, int count) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    do {
      const std::string log = server.Log();
      int seen = 0;
      for (size_t at = log.find(event); at != std::string::npos; at = log.find(event, at + 1)) {
        ++seen;
      }
      if (seen >= count) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    } while (std::chrono::steady_clock::now() < until);
    return false;
  }

  // Calls (≤ 20 s) until `token` is answered OK; true if it was.
  bool AwaitAccepted(const std::string& target, const std::string& token) {
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(20);
    do {
      if (Call(target, grpc::InsecureChannelCredentials(), token) == grpc::StatusCode::OK) {
        return true;
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    } while (std::chrono::steady_clock::now() < until);
    return false;
  }

  // Replaces the token file by rename, as a secret store or a ConfigMap update does.
  void RotateTokenFile(const std::string& text) {
    WriteFile(dir_ + "/token.new", text);
    ASSERT_EQ(std::rename((dir_ + "/token.new").c_str(), (dir_ + "/token").c_str()), 0);
  }

  std::string dir_;
};

TEST_F(SecurityTest, TlsServesVerifiedClientsOnly) {
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key"});
  // 127.0.0.1 (in the certificate) rather than localhost: no DNS lookup (c-ares leaks a few
  // bytes per lookup, which LeakSanitizer reports).
  const std::string target = server.target();
  EXPECT_EQ(Call(target, Tls(false)), grpc::StatusCode::OK);
  EXPECT_EQ(Call(target, grpc::InsecureChannelCredentials()), grpc::StatusCode::UNAVAILABLE);
}

TEST_F(SecurityTest, MtlsNeedsAClientCertificateFromTheCa) {
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key", "--tls_client_ca",
                        dir_ + "/ca.pem"});
  // 127.0.0.1 (in the certificate) rather than localhost: no DNS lookup (c-ares leaks a few
  // bytes per lookup, which LeakSanitizer reports).
  const std::string target = server.target();
  EXPECT_EQ(Call(target, Tls(true)), grpc::StatusCode::OK);
  EXPECT_NE(Call(target, Tls(false)), grpc::StatusCode::OK);
}

TEST_F(SecurityTest, TokenOverTls) {
  WriteFile(dir_ + "/token", "tok-123\n");
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key",
                        "--auth_token_file", dir_ + "/token"});
  // 127.0.0.1 (in the certificate) rather than localhost: no DNS lookup (c-ares leaks a few
  // bytes per lookup, which LeakSanitizer reports).
  const std::string target = server.target();
  EXPECT_EQ(Call(target, Tls(false), "tok-123"), grpc::StatusCode::OK);
  EXPECT_EQ(Call(target, Tls(false), "tok-124"), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Call(target, Tls(false)), grpc::StatusCode::UNAUTHENTICATED);
}

// The token file was read once at start: after a rotation and SIGHUP the revoked token still
// worked and the new one was refused until a restart, and nothing was logged.
TEST_F(SecurityTest, ARotatedTokenTakesEffectOnSighupWithoutARestart) {
  WriteFile(dir_ + "/token", "old-token\n");
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--auth_token_file",
                        dir_ + "/token", "--reload_interval=0"});
  const auto plain = grpc::InsecureChannelCredentials();
  EXPECT_EQ(Call(server.target(), plain, "old-token"), grpc::StatusCode::OK);
  EXPECT_EQ(Call(server.target(), plain, "new-token"), grpc::StatusCode::UNAUTHENTICATED);

  RotateTokenFile("new-token\n");
  server.Signal(SIGHUP);
  ASSERT_TRUE(AwaitAccepted(server.target(), "new-token")) << server.Log();
  EXPECT_EQ(Call(server.target(), plain, "old-token"), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(AwaitLogged(server, "auth_token_reloaded", 1)) << server.Log();
  EXPECT_EQ(server.Log().find("new-token"), std::string::npos) << "the log must not hold a token";

  // A version that holds no token leaves the tokens in force, and says why.
  RotateTokenFile(" \n");
  server.Signal(SIGHUP);
  ASSERT_TRUE(AwaitLogged(server, "auth_token_refused", 1)) << server.Log();
  EXPECT_THAT(server.Log(), ::testing::HasSubstr("holds no token"));
  EXPECT_EQ(Call(server.target(), plain, "new-token"), grpc::StatusCode::OK);
}

// The periodic reload check (--reload_interval) re-reads the token file too; a file of two tokens
// accepts both while clients move from one to the other.
TEST_F(SecurityTest, TheTokenFileIsReloadedOnTheReloadInterval) {
  WriteFile(dir_ + "/token", "old-token\n");
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--auth_token_file",
                        dir_ + "/token", "--reload_interval=100ms"});
  const auto plain = grpc::InsecureChannelCredentials();
  RotateTokenFile("old-token\nnew-token\n");
  ASSERT_TRUE(AwaitAccepted(server.target(), "new-token")) << server.Log();
  EXPECT_EQ(Call(server.target(), plain, "old-token"), grpc::StatusCode::OK);
  RotateTokenFile("new-token\n");
  ASSERT_TRUE(AwaitLogged(server, "auth_token_reloaded", 2)) << server.Log();
  EXPECT_EQ(Call(server.target(), plain, "old-token"), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Call(server.target(), plain, "new-token"), grpc::StatusCode::OK);
}

}  // namespace
}  // namespace trajpred::testing
