#include "client_writer.hpp"

#include <system_error>

namespace zstar::daemon {

void ClientWriter::flush_soon() {
    if (flush_asked_ || waiting_ || !socket_.is_open()) {
        return;  // a write is coming anyway, or never will
    }
    flush_asked_ = true;
    owner_.flush_later();
}

void ClientWriter::flush() {
    flush_asked_ = false;
    write_now();
}

void ClientWriter::write_now() {
    if (waiting_ || !socket_.is_open()) {
        return;  // the wait's completion writes (see the class comment); or closed
    }
    int err = 0;
    switch (queue_.send(socket_.native_handle(), err)) {
        case OutboundQueue::SendResult::WouldBlock:
            wait_writable();
            return;
        case OutboundQueue::SendResult::Failed:
            owner_.on_write_failed(std::generic_category().message(err));
            return;
        case OutboundQueue::SendResult::Drained:
            owner_.on_written();
            return;
    }
}

void ClientWriter::wait_writable() {
    waiting_ = true;
    socket_.async_wait(Socket::wait_write,
                       [this, alive = owner_.keep_alive()](const boost::system::error_code& ec) {
                           waiting_ = false;
                           if (!socket_.is_open()) {
                               return;  // closed meanwhile (the wait was cancelled)
                           }
                           if (ec) {
                               owner_.on_write_failed(ec.message());
                               return;
                           }
                           write_now();
                       });
}

}  // namespace zstar::daemon
