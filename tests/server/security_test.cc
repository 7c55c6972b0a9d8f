// TLS, mTLS and the bearer token end to end, with certificates made by the openssl CLI for the
// test (a CA, a server certificate for localhost/127.0.0.1, a client certificate).
#include <cstdlib>
#include <fstream>
#include <random>
#include <sstream>

#include "client/generated_scenes.h"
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

  std::string dir_;
};

TEST_F(SecurityTest, TlsServesVerifiedClientsOnly) {
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key"});
  const std::string target = "localhost:" + std::to_string(server.port());
  EXPECT_EQ(Call(target, Tls(false)), grpc::StatusCode::OK);
  EXPECT_EQ(Call(target, grpc::InsecureChannelCredentials()), grpc::StatusCode::UNAVAILABLE);
}

TEST_F(SecurityTest, MtlsNeedsAClientCertificateFromTheCa) {
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key", "--tls_client_ca",
                        dir_ + "/ca.pem"});
  const std::string target = "localhost:" + std::to_string(server.port());
  EXPECT_EQ(Call(target, Tls(true)), grpc::StatusCode::OK);
  EXPECT_NE(Call(target, Tls(false)), grpc::StatusCode::OK);
}

TEST_F(SecurityTest, TokenOverTls) {
  WriteFile(dir_ + "/token", "tok-123\n");
  ServerProcess server({"--model", "m=" + dir_ + "/model.safetensors", "--tls_cert",
                        dir_ + "/server.pem", "--tls_key", dir_ + "/server.key",
                        "--auth_token_file", dir_ + "/token"});
  const std::string target = "localhost:" + std::to_string(server.port());
  EXPECT_EQ(Call(target, Tls(false), "tok-123"), grpc::StatusCode::OK);
  EXPECT_EQ(Call(target, Tls(false), "tok-124"), grpc::StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(Call(target, Tls(false)), grpc::StatusCode::UNAUTHENTICATED);
}

}  // namespace
}  // namespace trajpred::testing
