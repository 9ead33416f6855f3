// Precompiled header for lfserve's Asio/Beast translation units (they take
// 10-14 s each to compile without it).
#pragma once
#include <utility>

#include <boost/asio.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
